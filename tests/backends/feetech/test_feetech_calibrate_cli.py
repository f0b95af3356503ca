"""`uamflight servo calibrate` against the emulator on a pseudo-terminal, through the real serial stack."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.arms import joint_rad_to_steps
from uamflight.backends.feetech.codec import Instruction
from uamflight.backends.feetech.emulator import FeetechEmulator
from uamflight.cli import main
from uamflight.config import load_vehicle

VEHICLE = load_vehicle()
SERVOS = {s.id: (side, i, s) for side in ("right", "left") for i, s in enumerate(VEHICLE.arms[side].servos)}
# a power-up homing error per joint [deg at the joint], of the size the hardware profile assumes
ZERO_ERROR_DEG = {11: 1.0, 32: -1.5, 13: 0.7, 1: -2.0, 2: 0.4, 3: 1.2}


def place(
    emu: FeetechEmulator,
    error_deg: dict[int, float],
    old_offset: dict[int, int] | None = None,
    pose: dict[str, tuple[float, float, float]] | None = None,
) -> None:
    """Each servo's joint reading `error_deg` off the pose under its `old_offset` (set_present takes the
    actual position: the servo reports actual - offset, and that count maps to the joint angle)."""
    for servo_id, (side, i, servo) in SERVOS.items():
        q_rad = (pose or {}).get(side, VEHICLE.arms[side].stowed_q_rad)[i]
        offset = (old_offset or {}).get(servo_id, 0)
        with emu.lock:
            emu.servo(servo_id).mem[31:33] = codec.encode_register(regs.HOMING_OFFSET, offset)
        reported = joint_rad_to_steps(q_rad + math.radians(error_deg.get(servo_id, 0.0)), servo)
        emu.set_present(servo_id, reported + offset)


def offsets(emu: FeetechEmulator) -> dict[int, int]:
    with emu.lock:
        return {i: emu.servo(i).homing_offset() for i in SERVOS}


def calibrate(capsys: pytest.CaptureFixture[str], emu: FeetechEmulator, *argv: str) -> tuple[int, str, str]:
    # a generous reply margin: the test machine is shared; deadlines are tested in test_feetech_bus
    code = main(["servo", "calibrate", "--port", emu.path, "--margin-ms", "30", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def rows(out: str) -> dict[int, list[str]]:
    """The table's rows by servo ID: arm, joint, ID, reading, expected, error_deg, offset, new_offset."""
    return {
        int(r[2]): r
        for r in (line.split() for line in out.splitlines())
        if len(r) >= 8 and r[0] in ("right", "left")
    }


def test_dry_run_prints_the_plan_and_writes_nothing(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    place(emulator, ZERO_ERROR_DEG, old_offset={32: 10})
    code, out, err = calibrate(capsys, emulator)
    assert code == 0, err
    table = rows(out)
    assert sorted(table) == sorted(SERVOS)
    for servo_id, (side, i, servo) in SERVOS.items():
        arm, joint, _, reading, expected, error_deg, old, new = table[servo_id][:8]
        assert (arm, joint) == (side, f"q{i + 1}")
        assert int(expected) == joint_rad_to_steps(VEHICLE.arms[side].stowed_q_rad[i], servo)
        # within a step's worth at the joint (the expected count is rounded)
        assert float(error_deg) == pytest.approx(ZERO_ERROR_DEG[servo_id], abs=360 / 4096 / servo.gear_ratio)
        assert int(new) == int(reading) + int(old) - int(expected)
    assert int(table[32][6]) == 10
    assert "dry run: nothing written; add --yes" in out
    assert not [p for p in emulator.requests if p.code == Instruction.WRITE]
    assert offsets(emulator) == dict.fromkeys(SERVOS, 0) | {32: 10}
    assert all(emulator.servo(i).eeprom_writes == 0 for i in SERVOS)


def test_yes_writes_verifies_persists_and_a_second_run_finds_every_joint_within_a_count(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    place(emulator, ZERO_ERROR_DEG, old_offset={1: -300, 13: 25})
    planned = {i: int(r[7]) for i, r in rows(calibrate(capsys, emulator)[1]).items()}
    code, out, err = calibrate(capsys, emulator, "--yes")
    assert code == 0, err
    assert "wrote Homing_Offset of 6 servo(s)" in out and "within 1 count" in out
    assert offsets(emulator) == planned
    for i in SERVOS:
        s = emulator.servo(i)
        assert s.mem[55] == 1 and s.eeprom_writes == 2  # the two offset bytes, written unlocked
        emulator.power_cycle(i)  # it was unlocked while written: it survives
    assert offsets(emulator) == planned
    code, out, err = calibrate(capsys, emulator, "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["dry_run"] is True and result["refusal"] is None and result["written_servo_ids"] == []
    assert len(result["servos"]) == 6
    for s in result["servos"]:
        assert abs(s["error_steps"]) <= 1 and s["new_offset_steps"] == s["old_offset_steps"]
        assert abs(s["error_deg"]) < 360 / 4096
    code, out, _ = calibrate(capsys, emulator)
    assert "0 of 6 joints more than 1 count from the pose" in out and "nothing to write" in out


def test_calibration_pose_from_a_vehicle_file(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    data = VEHICLE.model_dump(mode="json")
    pose = {"right": (1.5, 0.0, 1.2), "left": (-1.5, 0.0, -1.2)}
    for side, q in pose.items():
        data["arms"][side]["calibration_q_rad"] = list(q)
    path = tmp_path / "vehicle.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    place(emulator, ZERO_ERROR_DEG, pose=pose)
    code, out, err = calibrate(
        capsys, emulator, "--vehicle", str(path), "--pose", "calibration", "--yes", "--json"
    )
    assert code == 0, err
    result = json.loads(out)
    assert result["pose"] == "calibration" and result["verified"] is True
    assert sorted(result["written_servo_ids"]) == sorted(SERVOS)
    code, out, _ = calibrate(capsys, emulator, "--vehicle", str(path), "--pose", "calibration")
    assert code == 0 and "0 of 6 joints more than 1 count" in out


def _refused(capsys: pytest.CaptureFixture[str], emulator: FeetechEmulator, *argv: str) -> str:
    before = offsets(emulator)
    code, _, err = calibrate(capsys, emulator, "--yes", *argv)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert offsets(emulator) == before
    assert not [p for p in emulator.requests if p.code == Instruction.WRITE]
    assert all(emulator.servo(i).eeprom_writes == 0 for i in SERVOS)
    return err


def test_refuses_with_torque_on(emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]) -> None:
    place(emulator, ZERO_ERROR_DEG)
    with emulator.lock:
        emulator.servo(13).mem[regs.TORQUE_ENABLE.address] = 1
    err = _refused(capsys, emulator)
    assert "torque is on at servo 13" in err and "set by hand" in err


def test_refuses_an_arm_not_in_the_pose(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    place(emulator, ZERO_ERROR_DEG | {2: 25.0})
    err = _refused(capsys, emulator)
    assert "left q2 (servo 2) +25.0 deg from the stowed pose, more than 15 deg" in err


def test_refuses_an_offset_out_of_range(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    place(emulator, ZERO_ERROR_DEG | {11: -10.0}, old_offset={11: 1800})  # 10 deg at 4:1, direction -1: +455
    err = _refused(capsys, emulator)
    assert "Homing_Offset out of range (-2047..2047 steps): servo 11 needs 2255" in err


def test_refuses_a_pose_that_is_not_configured(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _refused(capsys, emulator, "--pose", "calibration")
    assert "arms.right.calibration_q_rad is not set" in err
    assert len(emulator.requests) == 0  # refused before the bus opened


def test_a_servo_that_does_not_take_the_offset_fails_verification(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    place(emulator, ZERO_ERROR_DEG)
    s = emulator.servo(2)
    write = s.write
    monkeypatch.setattr(s, "write", lambda a, d: None if a == regs.HOMING_OFFSET.address else write(a, d))
    code, _, err = calibrate(capsys, emulator, "--yes")
    assert code == 1
    assert "verification failed: servo 2 Homing_Offset reads 0, wrote" in err
    assert emulator.servo(2).mem[55] == 1 and emulator.servo(3).homing_offset() != 0


def test_a_missing_servo_is_a_bus_error(
    emulator: FeetechEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    emulator.faults(32).silent = True
    code, _, err = calibrate(capsys, emulator)
    assert code == 1 and "servo 32: no reply" in err and "Traceback" not in err
