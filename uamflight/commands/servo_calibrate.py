"""`uamflight servo calibrate`: set every joint's zero from a reference pose (EEPROM Homing_Offset).

The user turns torque off, holds both arms in the pose (stowed, or `calibration_q_rad` of vehicle.yaml)
and runs this; it reads every configured servo, prints what each reads against the pose and the offset
that corrects it, and only with --yes writes Homing_Offset (Lock = 0, write, Lock = 1, so it persists)
and reads back both the offset and the position. The arithmetic is `backends.feetech.calibration`.
Exit codes as the rest of `uamflight servo`: 2 for a user mistake (torque on, arm not in the pose,
offset out of range, pose not configured), 1 for the bus or a failed verification.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Awaitable, Callable, Sequence
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


POSES = ("stowed", "calibration")  # calibration.POSES, spelled out: the parser must not import the driver


def add_arguments(c: argparse.ArgumentParser) -> None:
    c.add_argument("--vehicle", default=None, help="vehicle config (default: the shipped vehicle.yaml)")
    c.add_argument(
        "--pose",
        choices=POSES,
        default="stowed",
        help="reference pose: arms.<side>.stowed_q_rad or arms.<side>.calibration_q_rad",
    )
    c.add_argument("--yes", action="store_true", help="write the offsets (EEPROM); without it a dry run")
    c.add_argument("--json", action="store_true", help="print the plan and the result as one JSON object")


def make_job(args: argparse.Namespace) -> Callable[[Any], Awaitable[int]]:
    """Load the vehicle and the pose before the bus opens: a config mistake raises ConfigError (exit 2)."""
    from uamflight.backends.feetech.calibration import reference_pose
    from uamflight.config import CONFIG_DIR, load_vehicle

    vehicle = load_vehicle(args.vehicle if args.vehicle is not None else CONFIG_DIR / "vehicle.yaml")
    reference_pose(vehicle, args.pose)

    async def job(bus: Any) -> int:
        return await _calibrate(bus, vehicle, args.pose, args.yes, args.json)

    return job


def _usage(message: str) -> int:
    print(f"uamflight servo calibrate: error: {message}", file=sys.stderr)
    return EXIT_USAGE


async def _read_all(bus: Any, reg: Any, ids: Sequence[int]) -> dict[int, int]:
    from uamflight.backends.feetech import codec

    replies = await bus.sync_read(reg.address, reg.size, ids)
    return {i: codec.decode_register(reg, replies[i].params) for i in ids}


async def _calibrate(bus: Any, vehicle: Any, pose: Any, yes: bool, as_json: bool) -> int:
    from uamflight.backends.feetech import calibration as cal
    from uamflight.backends.feetech import registers as regs
    from uamflight.config.vehicle import ARM_SIDES

    ids = [s.id for side in ARM_SIDES for s in vehicle.arms[side].servos]
    torque = await _read_all(bus, regs.TORQUE_ENABLE, ids)
    if on := [i for i in ids if torque[i]]:
        return _usage(
            f"torque is on at servo {', '.join(map(str, on))}: the pose is set by hand; "
            f"turn it off (uamflight servo torque --id N off) and run again"
        )
    present = await _read_all(bus, regs.PRESENT_POSITION, ids)
    offset = await _read_all(bus, regs.HOMING_OFFSET, ids)
    plans = cal.plan(vehicle, pose, {i: (present[i], offset[i]) for i in ids})
    reason = cal.refusal(plans, pose)
    todo = [p for p in plans if p.needs_write] if yes and reason is None else []
    result: dict[str, Any] = {
        "pose": pose,
        "servos": [p.as_dict() for p in plans],
        "refusal": reason,
        "dry_run": not yes,
        "written_servo_ids": [p.servo_id for p in todo],
        "verified": None,
    }
    if not as_json:
        _print_table(plans, pose)
    if reason is not None:
        if as_json:
            print(json.dumps(result))
        return _usage(reason)
    if not yes:
        if as_json:
            print(json.dumps(result))
        else:
            n = sum(p.needs_write for p in plans)
            print(
                f"dry run: nothing written; add --yes to write the {n} changed offset(s)"
                if n
                else "nothing to write: every offset is already the one the pose gives"
            )
        return EXIT_OK
    for p in todo:
        data = cal.encode_offset(p.new_offset_steps)
        await bus.write(p.servo_id, regs.LOCK.address, b"\x00", check=False)
        try:
            await bus.write(p.servo_id, regs.HOMING_OFFSET.address, data, check=False)
        finally:
            await bus.write(p.servo_id, regs.LOCK.address, b"\x01", check=False)
    problems = await _verify(bus, plans, ids)
    result["verified"] = not problems
    if as_json:
        print(json.dumps(result))
    if problems:
        print(f"uamflight servo calibrate: verification failed: {'; '.join(problems)}", file=sys.stderr)
        return EXIT_FAILED
    if not as_json:
        print(
            f"wrote Homing_Offset of {len(todo)} servo(s); read back: every joint within "
            f"{cal.VERIFY_TOLERANCE_STEPS} count of the {pose} pose, EEPROM locked"
        )
    return EXIT_OK


async def _verify(bus: Any, plans: Sequence[Any], ids: Sequence[int]) -> list[str]:
    """Offsets as written, every joint reads the pose within the tolerance, every servo locked again."""
    from uamflight.backends.feetech import calibration as cal
    from uamflight.backends.feetech import registers as regs

    offset = await _read_all(bus, regs.HOMING_OFFSET, ids)
    present = await _read_all(bus, regs.PRESENT_POSITION, ids)
    lock = await _read_all(bus, regs.LOCK, ids)
    problems = []
    for p in plans:
        i = p.servo_id
        if offset[i] != p.new_offset_steps:
            problems.append(f"servo {i} Homing_Offset reads {offset[i]}, wrote {p.new_offset_steps}")
        if abs(present[i] - p.expected_steps) > cal.VERIFY_TOLERANCE_STEPS:
            problems.append(f"servo {i} reads {present[i]}, expected {p.expected_steps}")
        if lock[i] != 1:
            problems.append(f"servo {i} EEPROM still unlocked")
    return problems


def _print_table(plans: Sequence[Any], pose: str) -> None:
    from uamflight.backends.feetech import calibration as cal

    print(f"reference: the {pose} pose of vehicle.yaml; positions and offsets in servo steps")
    print(
        f"{'arm':<6}{'joint':<6}{'ID':>4}{'reading':>9}{'expected':>10}{'error_deg':>11}"
        f"{'offset':>8}{'new_offset':>12}"
    )
    for p in plans:
        flag = "" if p.offset_fits and abs(p.error_deg) <= cal.MAX_POSE_ERROR_DEG else "  <-- refused"
        print(
            f"{p.side:<6}{p.joint:<6}{p.servo_id:>4}{p.present_steps:>9}{p.expected_steps:>10}"
            f"{p.error_deg:>+11.2f}{p.old_offset_steps:>8}{p.new_offset_steps:>12}{flag}"
        )
    off = [p for p in plans if abs(p.error_steps) > cal.VERIFY_TOLERANCE_STEPS]
    worst = max((abs(p.error_deg) for p in plans), default=0.0)
    print(
        f"{len(off)} of {len(plans)} joints more than {cal.VERIFY_TOLERANCE_STEPS} count from the pose "
        f"(largest error {worst:.2f} deg at the joint)"
    )
