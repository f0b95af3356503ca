"""The floor: what one asyncio loop pays for the companion computer's I/O at a flight's rates, and no more.

`python -m uamflight_sim.wire.floor --seconds S` prints one JSON line. A source process (not counted)
sends the autopilot's datagrams on loopback UDP at the rates `uamflight run` receives in flight (RATES_HZ:
the streams it asks for, at their sizes) and answers the servo bus's SYNC_READ on a pty as six servos do;
this process runs one asyncio loop that receives every datagram (a DatagramProtocol; the message id read,
the sample's fields unpacked with struct), runs the bus cycle at 100 Hz (the 14-byte SYNC_READ written,
its 126 bytes awaited under a deadline, the 50-byte SYNC_WRITE written) and sends 20 setpoints a second,
and measures its own user + system CPU per wall second. No MAVSDK, no pipeline, no mission, no log: the
part of the app's cost that no code above the loop can remove. `uamflight bench app` measures it at the
same time as its pair of flights, so the ratio of the two is free of the host's drift (docs/cost.md).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import resource
import select
import socket
import struct
import subprocess
import sys
import time
import tty
from typing import Any

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.bus import DEFAULT_MARGIN_S

#: msg id -> (datagrams a second, payload bytes): what a flight's link carries to the app (HIGHRES_IMU,
#: ACTUATOR_OUTPUT_STATUS of 8 motors, LOCAL_POSITION_NED, ATTITUDE_QUATERNION, EXTENDED_SYS_STATE,
#: HEARTBEAT, SYS_STATUS, BATTERY_STATUS, HOME_POSITION at the rates the app asks for or PX4 keeps)
RATES_HZ: dict[int, tuple[float, int]] = {
    105: (250.0, 63),
    375: (100.0, 44),
    32: (50.0, 28),
    31: (50.0, 48),
    245: (10.0, 2),
    0: (5.0, 9),
    1: (5.0, 31),
    147: (1.0, 36),
    242: (0.5, 52),
}
SERVO_CYCLE_HZ = 100.0
SETPOINT_HZ = 20.0
SERVO_IDS = (11, 32, 13, 1, 2, 3)
# The driver's own frames (14, 126 and 50 bytes) and reply margin
SYNC_READ = codec.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, SERVO_IDS)
SYNC_READ_REPLY = b"".join(codec.status(i, 0, bytes(regs.FEEDBACK_LENGTH)) for i in SERVO_IDS)
SYNC_WRITE = codec.sync_write(
    regs.GOAL_ADDRESS, regs.GOAL_LENGTH, {i: codec.encode_goal(regs.CENTER_STEPS, 100) for i in SERVO_IDS}
)
_HEADER = struct.Struct("<BBBBBBBHB")
_FIELDS = {
    105: struct.Struct("<Q12x3f"),
    375: struct.Struct("<QI8f"),
    32: struct.Struct("<I6f"),
    31: struct.Struct("<I4f"),
}


def _frame(msgid: int, payload_len: int, seq: int) -> bytes:
    head = _HEADER.pack(0xFD, payload_len, 0, 0, seq & 0xFF, 1, 1, msgid & 0xFFFF, msgid >> 16)
    return head + bytes(payload_len) + b"\x00\x00"


def source(port: int, pty_fd: int) -> None:
    """The autopilot and the servos: datagrams on their schedules, a reply to each SYNC_READ."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    os.set_blocking(pty_fd, False)
    t0 = time.monotonic()
    due = dict.fromkeys(RATES_HZ, t0)
    seq = received = replied = 0
    cycle_bytes = len(SYNC_READ) + len(SYNC_WRITE)
    while True:
        now = time.monotonic()
        for msgid, (hz, size) in RATES_HZ.items():
            if now >= due[msgid]:
                sock.sendto(_frame(msgid, size, seq), ("127.0.0.1", port))
                seq += 1
                due[msgid] += 1.0 / hz
        ready, _, _ = select.select([pty_fd], [], [], max(0.0, min(due.values()) - time.monotonic()))
        if ready:
            try:
                received += len(os.read(pty_fd, 4096))
            except BlockingIOError:
                continue
            # a cycle's read request is its first 14 bytes: one reply for each begun
            while received >= replied * cycle_bytes + len(SYNC_READ):
                os.write(pty_fd, SYNC_READ_REPLY)
                replied += 1


class _Receiver(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.datagrams = 0
        self.samples = 0

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.datagrams += 1
        fields = _FIELDS.get(data[7] | data[8] << 8 | data[9] << 16)
        if fields is not None:
            fields.unpack_from(data, 10)
            self.samples += 1


async def _bus_cycle(fd: int, counts: dict[str, int]) -> None:
    loop = asyncio.get_running_loop()
    waiter: asyncio.Future[None] | None = None
    got = 0

    def readable() -> None:
        nonlocal got
        try:
            got += len(os.read(fd, 4096))
        except BlockingIOError:
            return
        if waiter is not None and got >= len(SYNC_READ_REPLY) and not waiter.done():
            waiter.set_result(None)

    loop.add_reader(fd, readable)
    t_next = time.monotonic()
    while True:
        got = 0
        waiter = loop.create_future()
        os.write(fd, SYNC_READ)
        try:
            async with asyncio.timeout(DEFAULT_MARGIN_S + 0.02):
                await waiter
            counts["cycles"] += 1
        except TimeoutError:
            counts["timeouts"] += 1
        os.write(fd, SYNC_WRITE)
        t_next += 1.0 / SERVO_CYCLE_HZ
        await asyncio.sleep(max(0.0, t_next - time.monotonic()))


async def _setpoints(sink: socket.socket) -> None:
    """The offboard stream, sent as the app sends it (to a socket nobody reads: the kernel drops them)."""
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out.setblocking(False)
    frame, addr = _frame(84, 51, 0), sink.getsockname()
    try:
        while True:
            out.sendto(frame, addr)
            await asyncio.sleep(1.0 / SETPOINT_HZ)
    finally:
        out.close()


async def _measure(sock: socket.socket, sink: socket.socket, pty_fd: int, seconds: float) -> dict[str, Any]:
    loop = asyncio.get_running_loop()
    transport, receiver = await loop.create_datagram_endpoint(_Receiver, sock=sock)
    counts = {"cycles": 0, "timeouts": 0}
    try:
        async with asyncio.TaskGroup() as tg:
            bus = tg.create_task(_bus_cycle(pty_fd, counts), name="floor.bus")
            sp = tg.create_task(_setpoints(sink), name="floor.setpoints")
            await asyncio.sleep(1.0)  # the source's start-up
            d0, c0 = receiver.datagrams, dict(counts)
            r0, w0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            await asyncio.sleep(seconds)
            r1, w1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            bus.cancel()
            sp.cancel()
    finally:
        loop.remove_reader(pty_fd)
        transport.close()
    wall = w1 - w0
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {
        "wall_s": wall,
        "cpu_fraction": cpu / wall,
        "datagrams_per_s": (receiver.datagrams - d0) / wall,
        "bus_cycles_per_s": (counts["cycles"] - c0["cycles"]) / wall,
        "bus_timeouts": counts["timeouts"] - c0["timeouts"],
        "datagram_rate_asked_per_s": sum(hz for hz, _ in RATES_HZ.values()),
    }


def measure(seconds: float, event_loop: str = "asyncio") -> dict[str, Any]:
    """The source started, the loop measured for `seconds` after a second's start-up, all closed.
    `event_loop` uvloop: the same on uvloop's loop (what a loop in C saves of the floor)."""
    factory = None
    if event_loop == "uvloop":
        import uvloop

        factory = uvloop.new_event_loop
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    port = sock.getsockname()[1]
    src = subprocess.Popen(
        [sys.executable, "-m", "uamflight_sim.wire.floor", "--source", str(port), "--fd", str(slave)],
        pass_fds=(slave,),
    )
    try:
        with asyncio.Runner(loop_factory=factory) as runner:
            return {**runner.run(_measure(sock, sink, master, seconds)), "event_loop": event_loop}
    finally:
        src.kill()
        src.wait()
        for s in (sock, sink):
            s.close()
        os.close(master)
        os.close(slave)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m uamflight_sim.wire.floor", description=__doc__)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--event-loop", choices=("asyncio", "uvloop"), default="asyncio")
    p.add_argument("--source", type=int, help=argparse.SUPPRESS)
    p.add_argument("--fd", type=int, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.source is not None:
        source(args.source, args.fd)
        return 0
    print(json.dumps(measure(args.seconds, args.event_loop)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
