"""Servo model: each joint is a position-controlled Feetech servo behind its gear ratio.

PyBullet's POSITION_CONTROL motor is a velocity-level constraint v* = kp (q_d - q)/dt + v (with
velocityGain 1), clipped to +-maxVelocity, impulse <= force dt (notes section 2). So:
- bandwidth w_c  -> positionGain = w_c dt (a first-order lag with tau = 1/w_c);
- speed limit    -> maxVelocity = min(commanded speed, max_joint_speed, no-load speed / gear ratio);
- stall torque   -> force = servo stall torque x gear ratio.
maxVelocity needs setJointMotorControl2 (setJointMotorControlArray has no such argument), so a joint
is re-sent only when its command changes; joint states are read with one getJointStates call.
Reported: joint position quantized at the *servo shaft* (4096 counts/rev, i.e. 2 pi / 4096 / ratio at
the joint) with count noise, speed, and current = applied joint torque / (ratio K_t) plus the motor's
friction current (with the motion's sign while turning) plus noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as pb

from uamflight.config.vehicle import ARM_SIDES, ArmSide, VehicleConfig
from uamflight_sim.plant.hardware import JointHardware, quantize
from uamflight_sim.plant.sensors import VectorStream

#: Index of each arm's first joint (q1) in the six joints: right q1..q3 are 0..2, left q1..q3 are 3..5.
ARM_OFFSET: dict[ArmSide, int] = {"right": 0, "left": 3}
COUNTS_PER_REV = 4096
COUNT_RAD = 2.0 * math.pi / COUNTS_PER_REV


@dataclass(frozen=True)
class ServoSpec:
    """Servo-shaft numbers at 12 V (Feetech datasheets, rounded)."""

    stall_torque_nm: float
    no_load_speed_rad_s: float
    stall_current_a: float


SERVO_SPECS: dict[str, ServoSpec] = {
    "STS3215": ServoSpec(1.9, 4.7, 2.7),
    "STS3235": ServoSpec(2.9, 5.2, 2.5),
    "STS3250": ServoSpec(4.9, 5.2, 3.0),
    "ST3025": ServoSpec(2.9, 4.4, 2.5),
}
DEFAULT_SPEC = ServoSpec(1.9, 4.7, 2.7)
#: Position bandwidth of a servo's inner loop [rad/s] (tau ~ 40 ms).
BANDWIDTH_RAD_S = 25.0
#: Holding torque of a geared servo with torque off (backdrive friction), at the servo shaft [N m].
BACKDRIVE_NM = 0.15
#: The motor's friction current [A]: it opposes the motion while the joint turns, and takes the sign of
#: the load while it stands (then it holds, friction or not).
IDLE_CURRENT_A = 0.05
#: Joint speed [rad/s] above which the friction current follows the motion (a count a bus cycle or so).
MOVING_RAD_S = 0.01


class Servos:
    """The six joints (right q1..q3, left q1..q3) of one vehicle in one PyBullet client."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        body: int,
        joints: tuple[int, ...],
        cid: int,
        dt_s: float,
        normals: VectorStream,
        position_noise_counts: float,
        current_noise_a: float,
        hardware: JointHardware | None = None,
        current_lsb_a: float = 0.0,
    ) -> None:
        self.body, self.joints, self.cid = body, joints, cid
        self.kp = min(1.0, BANDWIDTH_RAD_S * dt_s)
        self.n = normals
        self.noise_counts = position_noise_counts
        self.noise_a = current_noise_a
        cfg = [(vehicle.arms[s], i) for s in ARM_SIDES for i in range(3)]
        self.ratio = [arm.servos[i].gear_ratio for arm, i in cfg]
        self.direction = [float(arm.servos[i].direction) for arm, i in cfg]
        self.offset = [arm.servos[i].offset_rad for arm, i in cfg]
        specs = [SERVO_SPECS.get(arm.servos[i].model, DEFAULT_SPEC) for arm, i in cfg]
        self.force = [s.stall_torque_nm * r for s, r in zip(specs, self.ratio, strict=True)]
        self.v_max = [
            min(arm.max_joint_speed_rad_s, s.no_load_speed_rad_s / r)
            for (arm, _), s, r in zip(cfg, specs, self.ratio, strict=True)
        ]
        self.kt = [s.stall_torque_nm / s.stall_current_a for s in specs]
        self.target = [arm.stowed_q_rad[i] for arm, i in cfg]
        # Per joint: counts per joint rad (signed), counts per rad/s, A per N m, offset, rad per count.
        self._consts = [
            (d * r / COUNT_RAD, r / COUNT_RAD, 1.0 / (r * kt), off, d * COUNT_RAD / r)
            for d, r, kt, off in zip(self.direction, self.ratio, self.kt, self.offset, strict=True)
        ]
        self.speed = list(self.v_max)
        self.enabled = [True] * 6
        self._dirty = [True] * 6
        self.hw = hardware  # None: the ideal servos (the code paths below are then the original ones)
        self.lsb_a = current_lsb_a

    def command(self, first: int, q: tuple[float, float, float], speed_rad_s: float) -> None:
        """Targets for joints first..first+2 (ARM_OFFSET: 0 right arm, 3 left arm) at most at speed_rad_s."""
        for k in range(3):
            j = first + k
            self.target[j] = float(q[k])
            self.speed[j] = max(1e-3, min(float(speed_rad_s), self.v_max[j]))
            self._dirty[j] = True

    def set_enabled(self, first: int, on: bool) -> None:
        """Torque on or off for joints first..first+2 (one arm, first from ARM_OFFSET)."""
        for j in range(first, first + 3):
            self.set_joint_enabled(j, on)

    def set_joint_enabled(self, j: int, on: bool) -> None:
        """Torque on or off for joint j alone (off: only the gear train's backdrive friction holds it)."""
        self.enabled[j] = on
        self._dirty[j] = True

    def apply(self) -> None:
        """Send changed commands to PyBullet (at the bus rate)."""
        hw = self.hw
        for j in range(6):
            if not self._dirty[j]:
                continue
            self._dirty[j] = False
            if self.enabled[j]:
                pb.setJointMotorControl2(
                    self.body,
                    self.joints[j],
                    pb.POSITION_CONTROL,
                    targetPosition=self.target[j] if hw is None else hw.sent_target(j, self.target[j]),
                    targetVelocity=0.0,
                    positionGain=self.kp,
                    velocityGain=1.0,
                    force=self.force[j],
                    maxVelocity=self.speed[j],
                    physicsClientId=self.cid,
                )
            else:
                pb.setJointMotorControl2(
                    self.body,
                    self.joints[j],
                    pb.VELOCITY_CONTROL,
                    targetVelocity=0.0,
                    force=BACKDRIVE_NM * self.ratio[j],
                    physicsClientId=self.cid,
                )

    def true_states(self) -> list[tuple[float, float, float]]:
        """(q, qdot, applied torque) per joint, exact."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.cid)
        return [(s[0], s[1], s[3]) for s in st]

    def read(self) -> tuple[list[float], list[float], list[float]]:
        """What the servo bus reports: quantized joint angle, speed, current (signed, joint direction)."""
        r12 = self.n.next()
        nc, na = self.noise_counts, self.noise_a
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.cid)
        qs, qds, cur = [], [], []
        hw = self.hw
        for j, (c_q, c_v, c_i, off, d_res) in enumerate(self._consts):
            s = st[j]
            q = s[0] if hw is None else hw.encoder(j, s[0], self.target[j])
            counts = round((q - off) * c_q + nc * r12[j])
            qs.append(off + counts * d_res)
            qds.append(round(s[1] * c_v) / c_v)
            amps = s[3] * c_i
            ref = s[1] if abs(s[1]) > MOVING_RAD_S else amps
            amps = amps + (IDLE_CURRENT_A if ref >= 0.0 else -IDLE_CURRENT_A) + na * r12[6 + j]
            cur.append(amps if hw is None else quantize(amps, self.lsb_a))
        if hw is not None:
            for j in hw.update([s[3] for s in st]):
                self._dirty[j] = True  # the deflections moved the true target
        return qs, qds, cur
