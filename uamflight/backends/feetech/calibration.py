"""Joint-zero calibration arithmetic: the Homing_Offset per servo that makes a reference pose read true.

A Feetech STS reports Present_Position = Actual_Position - Homing_Offset (register 31, sign-magnitude
with the sign in bit 11, so -2047..2047 steps; LeRobot's convention, shared notes/feetech-protocol.md).
With the arms held in a known pose q_ref, each servo should read `joint_rad_to_steps(q_ref)`; it reads
`present` under its current offset `old`, so its actual position is present + old and the offset that
makes it read the expected count is

    new = present + old - expected

No I/O here: `uamflight servo calibrate` reads the registers, calls `plan_servo` per servo, prints the
plan and writes it. The joint mapping is the driver's (`arms.joint_rad_to_steps`), so a calibrated
servo reads the pose exactly as the flight code will interpret it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.arms import joint_rad_to_steps, steps_to_joint_rad
from uamflight.config.vehicle import ARM_SIDES, ArmSide, ServoConfig, VehicleConfig
from uamflight.errors import ConfigError

assert regs.HOMING_OFFSET.sign_bit is not None
OFFSET_LIMIT_STEPS = (1 << regs.HOMING_OFFSET.sign_bit) - 1  # 2047: the magnitude below the sign bit
# A joint further than this from the reference is not in the pose (an arm not pushed home, a servo
# on the wrong joint, a wrapped single-turn reading): calibrating it would bake that in.
MAX_POSE_ERROR_DEG = 15.0
VERIFY_TOLERANCE_STEPS = 1  # the encoder's own jitter at rest
Pose = Literal["stowed", "calibration"]
POSES: tuple[Pose, ...] = ("stowed", "calibration")
JOINT_NAMES = ("q1", "q2", "q3")


def encode_offset(offset_steps: int) -> bytes:
    """The two register bytes; ValueError beyond +-2047 (the sign bit would be taken as magnitude)."""
    if not -OFFSET_LIMIT_STEPS <= offset_steps <= OFFSET_LIMIT_STEPS:
        raise ValueError(f"Homing_Offset {offset_steps} outside -{OFFSET_LIMIT_STEPS}..{OFFSET_LIMIT_STEPS}")
    return codec.encode_register(regs.HOMING_OFFSET, offset_steps)


def decode_offset(data: bytes | bytearray) -> int:
    return codec.decode_register(regs.HOMING_OFFSET, data)


def new_offset_steps(present_steps: int, old_offset_steps: int, expected_steps: int) -> int:
    """The offset under which the servo, unmoved, reads `expected_steps`."""
    return present_steps + old_offset_steps - expected_steps


def reference_pose(vehicle: VehicleConfig, pose: Pose) -> dict[ArmSide, tuple[float, float, float]]:
    """The joint angles [rad] per arm the user holds the arms in; ConfigError if the pose is not set."""
    out: dict[ArmSide, tuple[float, float, float]] = {}
    for side in ARM_SIDES:
        arm = vehicle.arms[side]
        if pose == "stowed":
            out[side] = arm.stowed_q_rad
        elif arm.calibration_q_rad is None:
            raise ConfigError(
                [f"vehicle: arms.{side}.calibration_q_rad is not set (needed by --pose {pose})"]
            )
        else:
            out[side] = arm.calibration_q_rad
    return out


@dataclass(frozen=True, slots=True)
class ServoPlan:
    """One servo's reading against the reference pose and the offset that corrects it."""

    side: ArmSide
    joint: str
    servo_id: int
    present_steps: int
    expected_steps: int
    old_offset_steps: int
    new_offset_steps: int
    error_deg: float  # at the joint: reading minus reference

    @property
    def error_steps(self) -> int:
        return self.present_steps - self.expected_steps

    @property
    def offset_fits(self) -> bool:
        return abs(self.new_offset_steps) <= OFFSET_LIMIT_STEPS

    @property
    def needs_write(self) -> bool:
        return self.new_offset_steps != self.old_offset_steps

    def as_dict(self) -> dict[str, object]:
        return {
            "side": self.side,
            "joint": self.joint,
            "servo_id": self.servo_id,
            "present_steps": self.present_steps,
            "expected_steps": self.expected_steps,
            "error_steps": self.error_steps,
            "error_deg": self.error_deg,
            "old_offset_steps": self.old_offset_steps,
            "new_offset_steps": self.new_offset_steps,
        }


def plan_servo(
    side: ArmSide,
    index: int,
    servo: ServoConfig,
    q_ref_rad: float,
    present_steps: int,
    old_offset_steps: int,
) -> ServoPlan:
    expected = joint_rad_to_steps(q_ref_rad, servo)
    return ServoPlan(
        side=side,
        joint=JOINT_NAMES[index],
        servo_id=servo.id,
        present_steps=present_steps,
        expected_steps=expected,
        old_offset_steps=old_offset_steps,
        new_offset_steps=new_offset_steps(present_steps, old_offset_steps, expected),
        error_deg=math.degrees(steps_to_joint_rad(present_steps, servo) - q_ref_rad),
    )


def plan(vehicle: VehicleConfig, pose: Pose, readings: dict[int, tuple[int, int]]) -> list[ServoPlan]:
    """Every configured servo in arm order; `readings[id]` = (Present_Position, Homing_Offset) [steps]."""
    q_ref = reference_pose(vehicle, pose)
    return [
        plan_servo(side, i, servo, q_ref[side][i], *readings[servo.id])
        for side in ARM_SIDES
        for i, servo in enumerate(vehicle.arms[side].servos)
    ]


def refusal(plans: list[ServoPlan], pose: Pose, max_error_deg: float = MAX_POSE_ERROR_DEG) -> str | None:
    """Why the plan must not be written (one line), or None."""
    far = [p for p in plans if not abs(p.error_deg) <= max_error_deg]
    if far:
        joints = ", ".join(f"{p.side} {p.joint} (servo {p.servo_id}) {p.error_deg:+.1f} deg" for p in far)
        return (
            f"{joints} from the {pose} pose, more than {max_error_deg:g} deg: "
            "put the arms into the pose (or check the servo IDs) and run again"
        )
    wide = [p for p in plans if not p.offset_fits]
    if wide:
        servos = ", ".join(f"servo {p.servo_id} needs {p.new_offset_steps}" for p in wide)
        return (
            f"Homing_Offset out of range (-{OFFSET_LIMIT_STEPS}..{OFFSET_LIMIT_STEPS} steps): {servos}; "
            "re-seat the horn by a spline or fix offset_rad in vehicle.yaml"
        )
    return None
