"""Joint-zero calibration arithmetic, and the emulator's Homing_Offset / EEPROM persistence model."""

from __future__ import annotations

import math

import pytest

from uamflight.backends.feetech import calibration as cal
from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.arms import joint_rad_to_steps, steps_to_joint_rad
from uamflight.backends.feetech.emulator import VirtualServo
from uamflight.commands import servo_calibrate
from uamflight.config import load_vehicle
from uamflight.config.vehicle import ArmConfig, ServoConfig
from uamflight.errors import ConfigError

STEP_DEG = 360.0 / regs.STEPS_PER_REV


def test_offset_encoding_uses_sign_bit_11_and_its_range() -> None:
    assert cal.OFFSET_LIMIT_STEPS == 2047
    assert cal.encode_offset(0) == b"\x00\x00"
    assert cal.encode_offset(5) == b"\x05\x00"
    assert cal.encode_offset(-1) == b"\x01\x08"  # 0x0801: bit 11 set, magnitude 1
    assert cal.encode_offset(-2047) == b"\xff\x0f"
    for value in (0, 1, -1, 46, -46, 2047, -2047, 1000, -1000):
        assert cal.decode_offset(cal.encode_offset(value)) == value
    for value in (2048, -2048, 4095, -32767):
        with pytest.raises(ValueError, match=r"outside -2047\.\.2047"):
            cal.encode_offset(value)


def test_new_offset_makes_the_unmoved_servo_read_the_expected_count() -> None:
    # Present = Actual - Offset: actual = present + old; the new offset moves the reading to expected
    for actual, old, expected in ((3475, 0, 3521), (3000, -300, 2900), (-2548, 12, -2526), (6599, 40, 6622)):
        present = actual - old
        new = cal.new_offset_steps(present, old, expected)
        assert actual - new == expected


@pytest.mark.parametrize("gear_ratio", [1.0, 2.0, 4.0])
@pytest.mark.parametrize("direction", [-1, 1])
def test_plan_converts_the_reading_through_ratio_and_direction(gear_ratio: float, direction: int) -> None:
    servo = ServoConfig(id=7, gear_ratio=gear_ratio, direction=direction, offset_rad=0.4)  # type: ignore[arg-type]
    q_ref = 1.1
    expected = joint_rad_to_steps(q_ref, servo)
    error_steps = 40
    p = cal.plan_servo("right", 2, servo, q_ref, expected + error_steps, old_offset_steps=-15)
    assert (p.servo_id, p.side, p.joint, p.expected_steps) == (7, "right", "q3", expected)
    assert p.error_steps == error_steps
    # error at the joint: servo steps / gear ratio, signed by the direction
    assert p.error_deg == pytest.approx(
        math.degrees(steps_to_joint_rad(expected, servo) - q_ref)
        + direction * error_steps * STEP_DEG / gear_ratio
    )
    assert p.new_offset_steps == -15 + error_steps
    assert p.needs_write and p.offset_fits


def test_a_servo_already_calibrated_needs_no_write() -> None:
    servo = ServoConfig(id=1, gear_ratio=4.0, direction=1, offset_rad=-1.75)
    expected = joint_rad_to_steps(-1.1853, servo)
    p = cal.plan_servo("left", 0, servo, -1.1853, expected, old_offset_steps=45)
    assert p.error_steps == 0 and p.new_offset_steps == 45 and not p.needs_write
    assert abs(p.error_deg) < STEP_DEG / 4.0  # only the rounding of the expected count


def _shipped_plan(error_steps: dict[int, int], old: dict[int, int] | None = None) -> list[cal.ServoPlan]:
    vehicle = load_vehicle()
    q_ref = cal.reference_pose(vehicle, "stowed")
    readings = {}
    for side in ("right", "left"):
        for q, s in zip(q_ref[side], vehicle.arms[side].servos, strict=True):
            readings[s.id] = (joint_rad_to_steps(q, s) + error_steps.get(s.id, 0), (old or {}).get(s.id, 0))
    return cal.plan(vehicle, "stowed", readings)


def test_plan_covers_every_configured_servo_in_arm_order_and_accepts_small_errors() -> None:
    plans = _shipped_plan({11: 46, 3: -23})
    assert [p.servo_id for p in plans] == [11, 32, 13, 1, 2, 3]
    assert [p.new_offset_steps for p in plans] == [46, 0, 0, 0, 0, -23]
    assert cal.refusal(plans, "stowed") is None


def test_refusal_when_a_joint_is_far_from_the_pose() -> None:
    # servo 32 drives q2 1:1: 20 deg at the joint = 228 steps
    plans = _shipped_plan({32: round(20.0 / STEP_DEG)})
    reason = cal.refusal(plans, "stowed")
    assert reason is not None
    assert "right q2 (servo 32)" in reason and "more than 15 deg" in reason and "\n" not in reason
    # within the bound at the joint although many servo steps: the 4:1 pivot, 14 deg = 637 steps
    assert cal.refusal(_shipped_plan({11: round(14.0 * 4 / STEP_DEG)}), "stowed") is None


def test_refusal_when_the_offset_leaves_the_register_range() -> None:
    plans = _shipped_plan({2: 30}, old={2: 2040})
    reason = cal.refusal(plans, "stowed")
    assert reason is not None and "Homing_Offset out of range" in reason and "servo 2 needs 2070" in reason
    assert not plans[4].offset_fits


def test_calibration_pose_must_be_configured_and_within_the_limits() -> None:
    vehicle = load_vehicle()
    with pytest.raises(ConfigError, match=r"arms.right.calibration_q_rad is not set"):
        cal.reference_pose(vehicle, "calibration")
    right = vehicle.arms["right"].model_dump()
    ArmConfig.model_validate({**right, "calibration_q_rad": (1.0, 0.0, 1.0)})
    with pytest.raises(ValueError, match=r"calibration_q_rad\[1\] = 0.9 is outside q2 limits"):
        ArmConfig.model_validate({**right, "calibration_q_rad": (1.0, 0.9, 1.0)})


def test_the_cli_pose_choices_are_the_module_ones() -> None:
    assert servo_calibrate.POSES == cal.POSES


# --- the emulator's offset model ------------------------------------------------------------------------


def _offset_write(s: VirtualServo, value: int) -> None:
    s.write(regs.HOMING_OFFSET.address, codec.encode_register(regs.HOMING_OFFSET, value))


def _present(s: VirtualServo) -> int:
    return codec.decode_register(regs.PRESENT_POSITION, s.mem, regs.PRESENT_POSITION.address)


def test_emulated_servo_reports_actual_minus_homing_offset_and_takes_goals_in_that_frame() -> None:
    s = VirtualServo(1)
    s.position_steps = 3000.0
    s.mem[55] = 0
    _offset_write(s, -100)
    assert _present(s) == 3100
    _offset_write(s, 250)
    assert _present(s) == 2750
    s.mem[40] = 1  # torque on, goal 2800 in the reported frame = actual 3050
    s.mem[42:44] = codec.encode_register(regs.GOAL_POSITION, 2800)
    s.step(1.0)
    assert s.position_steps == pytest.approx(3050.0) and _present(s) == 2800


def test_emulated_eeprom_persists_only_writes_made_while_unlocked() -> None:
    s = VirtualServo(1)
    s.position_steps = 2000.0
    _offset_write(s, 30)  # locked: takes effect, but is lost at power-off
    assert _present(s) == 1970 and s.eeprom_writes == 0
    s.power_cycle()
    assert _present(s) == 2000
    s.mem[55] = 0
    _offset_write(s, 30)
    s.mem[40] = 1
    s.power_cycle()
    assert _present(s) == 1970 and s.mem[55] == 1 and s.mem[40] == 0
