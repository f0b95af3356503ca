"""`uamflight servo ...`: find, inspect and configure Feetech servos; run the servo emulator.

Every user mistake gives one line and an exit code: 2 for usage (bad ID, unknown register, an EEPROM
write without --yes), 1 for the bus (no such port, no reply). EEPROM writes are wrapped in
Lock = 0 ... Lock = 1 so they persist, and need --yes because they survive power cycles (a wrong ID or
baud can make a servo vanish from the bus). `calibrate` without --yes is a dry run (exit 0) that
prints what it would write.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Awaitable, Callable
from typing import Any

from uamflight.commands import servo_calibrate

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
SCAN_MARGIN_S = 0.002  # a ping is 12 bytes (0.12 ms at 1 Mbaud): 2 ms is plenty for a present servo
CLI_MARGIN_S = 0.01  # interactive use: tolerate slow adapters (FTDI latency timer) over speed


def _servo_id(text: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"servo ID must be an integer 0..253, got {text!r}") from None
    if not 0 <= value <= 253:
        raise argparse.ArgumentTypeError(f"servo ID must be 0..253 (254 is broadcast), got {value}")
    return value


def _id_range(text: str) -> list[int]:
    ids: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        first = _servo_id(lo)
        ids.extend(range(first, _servo_id(hi) + 1) if hi else [first])
    return ids


def add_parser(sub: Any) -> None:
    p = sub.add_parser("servo", help="Feetech servo bus tools (scan, read, write, emulate)")
    ssub = p.add_subparsers(dest="servo_command", metavar="ACTION", required=True)

    def cmd(name: str, help_: str, port: bool = True) -> argparse.ArgumentParser:
        c: argparse.ArgumentParser = ssub.add_parser(name, help=help_)
        if port:
            c.add_argument("--port", required=True, help="serial port of the bus adapter (or emulator pty)")
            c.add_argument("--baud", type=int, default=1_000_000, help="bus baud rate [bit/s]")
            c.add_argument(
                "--margin-ms",
                type=float,
                default=None,
                help="reply deadline beyond the wire time [ms] (default 2 for scan, 10 otherwise)",
            )
        c.set_defaults(func=run)
        return c

    c = cmd("scan", "list every servo that answers a ping")
    c.add_argument("--ids", type=_id_range, default=list(range(254)), help="e.g. 0-253 or 1,2,11-13")
    c.add_argument("--retries", type=int, choices=range(4), default=0, help="retries per ID (default 0)")
    cmd("ping", "ping one servo").add_argument("--id", type=_servo_id, required=True)
    c = cmd("read", "read one register")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("--reg", required=True, help="register name (e.g. Present_Position) or address")
    c = cmd("write", "write one register (EEPROM registers need --yes)")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("--reg", required=True)
    c.add_argument("--value", type=int, required=True)
    c.add_argument("--yes", action="store_true", help="confirm a persistent EEPROM write")
    c = cmd("move", "set a goal position [steps] (torque must be on)")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("--position", type=int, required=True, help="goal [steps], 2048 = mid")
    c.add_argument("--speed", type=int, default=500, help="goal speed [steps/s]; 0 = maximum")
    c = cmd("torque", "torque on or off")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("state", choices=("on", "off"))
    c = cmd("set-id", "change a servo's ID (EEPROM, needs --yes)")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("--new-id", type=_servo_id, required=True)
    c.add_argument("--yes", action="store_true")
    c = cmd("set-baud", "change a servo's baud rate (EEPROM, needs --yes)")
    c.add_argument("--id", type=_servo_id, required=True)
    c.add_argument("--new-baud", type=int, required=True, help="one of 1000000 500000 250000 128000 ...")
    c.add_argument("--yes", action="store_true")
    c = cmd("calibrate", "set each joint's zero from a reference pose (Homing_Offset, EEPROM: needs --yes)")
    servo_calibrate.add_arguments(c)
    c = cmd("emulate", "run virtual servos on a pseudo-terminal until Ctrl-C", port=False)
    c.add_argument("--ids", default="11,32,13,1,2,3", help="comma-separated servo IDs")
    c.add_argument("--echo", action="store_true", help="echo every request like some adapters")


def _usage(message: str) -> int:
    print(f"uamflight servo: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def _refuse_eeprom(what: str) -> int:
    return _usage(f"{what} is an EEPROM write that persists across power cycles; add --yes to do it")


def run(args: argparse.Namespace) -> int:
    from uamflight.backends.feetech import registers as regs

    action = args.servo_command
    if action == "emulate":
        from uamflight.backends.feetech.emulator import parse_ids, serve_forever

        try:
            ids = parse_ids(args.ids)
        except ValueError as exc:
            return _usage(str(exc))
        print("serving virtual servos; Ctrl-C to stop", file=sys.stderr)
        return serve_forever(ids, echo=args.echo)

    job: Callable[[Any], Awaitable[int]]
    if action in ("read", "write"):
        try:
            reg = regs.lookup(args.reg)
        except KeyError as exc:
            return _usage(str(exc.args[0]))
        if action == "write":
            if reg.access == "R":
                return _usage(f"{reg.name} is read-only")
            if reg.area == "EEPROM" and not args.yes:
                return _refuse_eeprom(f"{reg.name} (address {reg.address})")
            try:
                from uamflight.backends.feetech import codec

                data = codec.encode_register(reg, args.value)
            except ValueError as exc:
                return _usage(str(exc))
            job = _job_write(args.id, reg, data)
        else:
            job = _job_read(args.id, reg)
    elif action == "set-id":
        if not args.yes:
            return _refuse_eeprom("set-id")
        job = _job_set_id(args.id, args.new_id)
    elif action == "set-baud":
        if args.new_baud not in regs.BAUD_TO_CODE:
            return _usage(
                f"baud {args.new_baud} not supported; one of {sorted(regs.BAUD_TO_CODE, reverse=True)}"
            )
        if not args.yes:
            return _refuse_eeprom("set-baud")
        job = _job_set_baud(args.id, args.new_baud, args.port)
    elif action == "calibrate":
        job = servo_calibrate.make_job(args)  # loads the vehicle: a config mistake exits 2 here
    elif action == "scan":
        job = _job_scan(args.ids)
    elif action == "ping":
        job = _job_ping(args.id)
    elif action == "move":
        job = _job_move(args.id, args.position, args.speed)
    elif action == "torque":
        job = _job_torque(args.id, args.state == "on")
    else:  # argparse restricts the choices
        return _usage(f"unknown action {action}")
    if not 9600 <= args.baud <= 3_000_000:  # the range FeetechArmsConfig accepts; 0 would divide by zero
        return _usage(f"--baud must be within 9600..3000000, got {args.baud}")
    retries = args.retries if action == "scan" else 2  # a scan expects silence from most IDs
    margin_s = SCAN_MARGIN_S if action == "scan" else CLI_MARGIN_S
    if args.margin_ms is not None:
        if not 0.0 < args.margin_ms <= 1000.0:
            return _usage(f"--margin-ms must be in (0, 1000], got {args.margin_ms}")
        margin_s = args.margin_ms / 1e3
    return asyncio.run(_with_bus(args.port, args.baud, retries, margin_s, job))


async def _with_bus(
    port: str, baud: int, retries: int, margin_s: float, job: Callable[[Any], Awaitable[int]]
) -> int:
    from uamflight.backends.feetech.bus import FeetechBus

    async with FeetechBus(port, baud, retries=retries, margin_s=margin_s) as bus:
        return await job(bus)


def _job_scan(ids: list[int]) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import codec
        from uamflight.backends.feetech import registers as regs
        from uamflight.errors import ServoError, ServoTimeout

        found = 0
        print(f"{'ID':>3}  {'model':<14} {'firmware':<8} {'voltage':>8} {'temp':>6} {'position':>9}")
        for k, servo_id in enumerate(ids, 1):
            try:
                await bus.ping(servo_id)
                info = await bus.read(servo_id, 0, 5, check=False)
                state = await bus.read(servo_id, 56, 8, check=False)
            except ServoTimeout:
                pass
            except ServoError as exc:
                print(f"{servo_id:>3}  answered but: {type(exc).__name__}: {exc}")
            else:
                found += 1
                model = codec.decode_register(regs.MODEL_NUMBER, info.params, 3)
                pos = codec.decode_register(regs.PRESENT_POSITION, state.params, 0)
                flags = codec.flag_names(state.code)
                print(
                    f"{servo_id:>3}  {regs.model_name(model) + f' ({model})':<14} "
                    f"{info.params[0]}.{info.params[1]:<6} {state.params[6] / 10:>7.1f}V "
                    f"{state.params[7]:>5}C {pos:>9}" + (f"  faults: {','.join(flags)}" if flags else "")
                )
            if k % 32 == 0 or k == len(ids):
                print(f"scanned {k}/{len(ids)} IDs, {found} found", file=sys.stderr)
        if not found:
            print(f"no servo answered on {bus.port} at {bus.baud} baud", file=sys.stderr)
            return EXIT_FAILED
        return EXIT_OK

    return job


def _job_ping(servo_id: int) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import codec

        error = await bus.ping(servo_id)
        flags = codec.flag_names(error)
        print(f"servo {servo_id}: ok" + (f" (faults: {','.join(flags)})" if flags else ""))
        return EXIT_OK

    return job


def _job_read(servo_id: int, reg: Any) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import codec

        packet = await bus.read(servo_id, reg.address, reg.size, check=False)
        value = codec.decode_register(reg, packet.params)
        unit = f" [{reg.unit}]" if reg.unit else ""
        flags = codec.flag_names(packet.code)
        print(
            f"servo {servo_id} {reg.name} = {value}{unit}" + (f"  faults: {','.join(flags)}" if flags else "")
        )
        return EXIT_OK

    return job


async def _eeprom_write(bus: Any, servo_id: int, address: int, data: bytes) -> None:
    """Unlock and write; the caller re-locks (from the new ID after an ID change)."""
    from uamflight.backends.feetech import registers as regs
    from uamflight.errors import ServoTimeout

    await bus.write(servo_id, regs.LOCK.address, b"\x00", check=False)
    try:
        await bus.write(servo_id, address, data, check=False)
    except ServoTimeout:
        if address not in (regs.ID.address, regs.BAUD_RATE.address):
            raise  # only an ID or baud change may legitimately answer from elsewhere


def _job_write(servo_id: int, reg: Any, data: bytes) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import registers as regs

        if reg.area == "EEPROM":
            await _eeprom_write(bus, servo_id, reg.address, data)
            await bus.write(servo_id, regs.LOCK.address, b"\x01", check=False)
        else:
            await bus.write(servo_id, reg.address, data, check=False)
        print(f"servo {servo_id} {reg.name} <- {data.hex(' ')}")
        return EXIT_OK

    return job


def _job_move(servo_id: int, position: int, speed: int) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import codec
        from uamflight.backends.feetech import registers as regs

        try:
            goal = codec.encode_goal(position, speed)
        except ValueError as exc:
            print(f"uamflight servo: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if not await bus.read_register(servo_id, regs.TORQUE_ENABLE, check=False):
            print(
                f"servo {servo_id}: torque is off; the goal is stored but it will not move", file=sys.stderr
            )
        await bus.write(servo_id, regs.GOAL_ADDRESS, goal, check=False)
        print(f"servo {servo_id}: goal {position} steps at {speed} steps/s")
        return EXIT_OK

    return job


def _job_torque(servo_id: int, on: bool) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import registers as regs

        await bus.write_register(servo_id, regs.TORQUE_ENABLE, 1 if on else 0, check=False)
        print(f"servo {servo_id}: torque {'on' if on else 'off'}")
        return EXIT_OK

    return job


def _job_set_id(old: int, new: int) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import registers as regs
        from uamflight.errors import ServoTimeout

        if old == new:
            print(f"servo {old}: already has ID {new}")
            return EXIT_OK
        try:
            await bus.ping(new)
        except ServoTimeout:
            pass
        else:
            print(f"uamflight servo: error: ID {new} is already taken on this bus", file=sys.stderr)
            return EXIT_FAILED
        await bus.ping(old)
        await _eeprom_write(bus, old, regs.ID.address, bytes((new,)))
        await bus.write(new, regs.LOCK.address, b"\x01", check=False)
        await bus.ping(new)
        print(f"servo {old} is now ID {new}")
        return EXIT_OK

    return job


def _job_set_baud(servo_id: int, baud: int, port: str) -> Callable[[Any], Awaitable[int]]:
    async def job(bus: Any) -> int:
        from uamflight.backends.feetech import registers as regs
        from uamflight.backends.feetech.bus import FeetechBus

        await bus.ping(servo_id)
        await _eeprom_write(bus, servo_id, regs.BAUD_RATE.address, bytes((regs.BAUD_TO_CODE[baud],)))
        await bus.close()
        async with FeetechBus(port, baud, retries=2, margin_s=0.01) as new_bus:
            await new_bus.write(servo_id, regs.LOCK.address, b"\x01", check=False)
            await new_bus.ping(servo_id)
        print(f"servo {servo_id} now talks at {baud} baud")
        return EXIT_OK

    return job
