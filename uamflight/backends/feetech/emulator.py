"""Virtual Feetech STS servos answering the bus protocol on a pseudo-terminal.

`FeetechEmulator(ids).start()` opens a pty pair and returns the slave path; the real driver opens that
path as if it were the USB adapter. Each servo has the STS memory table. Standalone, a servo with torque
on moves its present position toward the goal at the goal speed (0 = the servo's maximum); driven
externally (`set_present`, from the SITL joints) it reports what it is told and only stores goals.
Positions given and modelled are the actual (mechanical) ones; a servo reports, as a real STS does,
Present_Position = actual - Homing_Offset (register 31), and takes its goals in that frame too.
EEPROM writes take effect at once; they persist (survive `power_cycle`) only if made while Lock = 0.

Why a thread and not an asyncio task: tests and the CLI drive the emulator from synchronous code and
from event loops that come and go (one per pytest test); a thread that owns the master fd is
independent of all of them, and select() releases the GIL so the driver's loop is not starved.
The bench runs it in its own process (`python -m uamflight.backends.feetech.emulator`) to keep its
cost out of the driver's CPU time. A process with a busy thread of its own (the wire-level world, whose
physics loop holds the GIL most of the time and lets go of it only for sub-millisecond waits) serves the
bus from that thread instead: `start(threaded=False)`, `fileno()` in its select, `pump()` after it. A
thread there was starved for up to 0.84 s at a time whenever the machine had other work (the GIL goes
back to the thread that let go of it for a short wait before a woken waiter is scheduled, and that
waiter then waits again): the soak's "servo bus silent" aborts.

Fault injection per servo (`faults(id)`): silent, corrupt the next N replies' checksum, reply late,
report error bits; bus-wide: echo every request (as some half-duplex adapters do), garbage before the
next reply. Writes to ID change the ID after the reply (sent from the old ID); baud changes are stored
but a pty has no baud rate.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import sys
import threading
import time
import tty
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Self

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.codec import BROADCAST_ID, Instruction, Packet
from uamflight.backends.feetech.virtual_servo import MAX_SPEED_STEPS_S, ServoFaults, VirtualServo

__all__ = ["MAX_SPEED_STEPS_S", "BusTiming", "FeetechEmulator", "ServoFaults", "VirtualServo"]

_IDLE_POLL_S = 0.02


@dataclass
class BusTiming:
    """How promptly the emulator's thread ran (the world's side of a silent bus: was it the servos?).

    `longest_wake_s` is the longest interval between two of its loop's wake-ups (an idle loop wakes every
    20 ms; much more means the thread did not run: starved, or the lock held), or between two `pump`
    calls when unthreaded (the caller's loop did not come round), `longest_turn_s` the
    longest from a read to the end of its replies' writes, deliberate reply delays excluded; each with
    the monotonic time it ended at (the same clock as the app's on one host)."""

    longest_wake_s: float = 0.0
    longest_wake_end_s: float = 0.0
    longest_turn_s: float = 0.0
    longest_turn_end_s: float = 0.0
    wakes_over_100ms: int = 0
    requests: int = 0


class FeetechEmulator:
    """N virtual servos on one pseudo-terminal. Use as a context manager or start()/stop()."""

    def __init__(self, ids: Sequence[int], models: Mapping[int, int] | None = None, echo: bool = False):
        self._servos: dict[int, VirtualServo] = {
            i: VirtualServo(i, (models or {}).get(i, regs.MODEL_NUMBERS["STS3215"])) for i in ids
        }
        self.echo = echo
        self.requests: deque[Packet] = deque(maxlen=1000)
        self.garbage_before_next_reply = b""
        self.lock = threading.Lock()  # guards the servos' memory against the caller's thread
        self._master = -1
        self._slave = -1
        self.path = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._parser = codec.StreamParser()
        self._last_step = time.monotonic()
        self.timing = BusTiming()
        self._due: deque[tuple[float, bytes]] = deque()  # unthreaded: (monotonic due time, bytes)
        self._pumped = self._last_step

    # --- lifecycle ------------------------------------------------------------------------------------

    def start(self, threaded: bool = True) -> str:
        """Open a new pty (again after `stop`: an adapter plugged back; the servos keep their memory).

        `threaded=False`: no thread; the caller selects on `fileno()` and calls `pump()`."""
        self._stop.clear()
        self._parser = codec.StreamParser()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no line discipline: 0x0D, 0x11, 0x13 must pass untouched
        tty.setraw(self._master)
        self.path = os.ttyname(self._slave)
        self._due.clear()
        self._pumped = time.monotonic()
        if threaded:
            self._thread = threading.Thread(target=self._run, name="feetech-emulator", daemon=True)
            self._thread.start()
        else:
            os.set_blocking(self._master, False)
        return self.path

    def fileno(self) -> int:
        """The bus side of the pty (-1 while unplugged)."""
        return self._master

    def pump(self) -> float | None:
        """Unthreaded: answer what the driver sent since the last call, without blocking; the seconds
        until a reply delayed on purpose is due (None: nothing waits)."""
        if self._master < 0:
            return None
        now = time.monotonic()
        self._note_wake(now - self._pumped, now)
        self._pumped = now
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, InterruptedError):
            data = b""
        except OSError:
            return None  # the driver's side closed: nothing to answer
        if data:
            at = now
            served = self._serve(data)
            for chunks in served:
                for delay_s, chunk in chunks:
                    at += delay_s
                    self._due.append((at, chunk))
            self.timing.requests += len(served)
        while self._due and self._due[0][0] <= now:
            _, chunk = self._due[0]
            try:
                n = os.write(self._master, chunk)
            except BlockingIOError:
                break  # the driver is not reading: the rest waits for the next pump
            except OSError:
                self._due.clear()
                return None
            if n < len(chunk):
                self._due[0] = (now, chunk[n:])
                break
            self._due.popleft()
        if data:
            done = time.monotonic()
            self._note_turn(done - now, done)
        return max(0.0, self._due[0][0] - now) if self._due else None

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    # --- the caller's handles -------------------------------------------------------------------------

    def servo(self, servo_id: int) -> VirtualServo:
        return self._servos[servo_id]

    @property
    def ids(self) -> list[int]:
        return sorted(self._servos)

    def faults(self, servo_id: int) -> ServoFaults:
        return self._servos[servo_id].faults

    def set_present(
        self,
        servo_id: int,
        position_steps: float,
        speed_steps_s: float = 0.0,
        load_permille: int = 0,
        current_counts: int | None = None,
    ) -> None:
        """Drive a servo from outside (SITL joints): it reports these values (the position minus its
        Homing_Offset) until `release`. The position is the actual one [steps]."""
        with self.lock:
            s = self._servos[servo_id]
            s.external = True
            s.position_steps, s.speed_steps_s, s.load_permille = position_steps, speed_steps_s, load_permille
            if current_counts is not None:
                s.current_counts = current_counts
            s._store(s.mem)

    def power_cycle(self, servo_id: int) -> None:
        with self.lock:
            self._servos[servo_id].power_cycle()

    def release(self, servo_id: int) -> None:
        with self.lock:
            self._servos[servo_id].external = False

    def goal(self, servo_id: int) -> tuple[int, int]:
        with self.lock:
            return self._servos[servo_id].goal()

    # --- the bus side ---------------------------------------------------------------------------------

    def _run(self) -> None:
        timing = self.timing
        woke = time.monotonic()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], _IDLE_POLL_S)
                data = os.read(self._master, 4096) if ready else b""
            except OSError:
                return  # fd closed under us by stop()
            t_read = time.monotonic()
            self._note_wake(t_read - woke, t_read)
            woke = t_read
            out = self._serve(data)
            if out:
                # Counted before the replies go out: a driver that has its reply reads these already (they
                # were updated after the write, and a test on a loaded host read 0 requests after a ping).
                timing.requests += len(out)
                t_done = time.monotonic()
                self._note_turn(t_done - t_read, t_done)
            delayed_s = 0.0
            for chunks in out:
                for delay_s, chunk in chunks:
                    if delay_s > 0.0:
                        time.sleep(delay_s)
                        delayed_s += delay_s
                    try:
                        os.write(self._master, chunk)
                    except OSError:
                        return
            woke += delayed_s  # a deliberate delay is not the thread held up

    def _note_turn(self, turn_s: float, now: float) -> None:
        if turn_s > self.timing.longest_turn_s:
            self.timing.longest_turn_s, self.timing.longest_turn_end_s = turn_s, now

    def _note_wake(self, gap_s: float, now: float) -> None:
        timing = self.timing
        if gap_s > timing.longest_wake_s:
            timing.longest_wake_s, timing.longest_wake_end_s = gap_s, now
        if gap_s > 0.1:
            timing.wakes_over_100ms += 1

    def _serve(self, data: bytes) -> list[list[tuple[float, bytes]]]:
        """The servos move on to now and answer the complete packets in `data`: per packet, its chunks."""
        with self.lock:
            # Wall time on purpose: this stands in for servos on a real bus (the bench, `servo emulate`,
            # the wire-level world), which move in real time whatever clock the app runs on.
            now = time.monotonic()
            for s in self._servos.values():
                s.step(now - self._last_step)
            self._last_step = now
            return [self._execute(item) for item in self._parser.feed(data) if isinstance(item, Packet)]

    def _reply(self, s: VirtualServo, data: bytes = b"") -> tuple[float, bytes]:
        frame = bytearray(codec.status(s.servo_id, s.faults.error_bits, data))
        if s.faults.corrupt_replies > 0:
            s.faults.corrupt_replies -= 1
            frame[-1] ^= 0x5A
        return s.faults.delay_s, bytes(frame)

    def _targets(self, servo_id: int) -> list[VirtualServo]:
        if servo_id == BROADCAST_ID:
            return [self._servos[i] for i in sorted(self._servos)]
        s = self._servos.get(servo_id)
        return [s] if s is not None else []

    def _execute(self, pkt: Packet) -> list[tuple[float, bytes]]:
        """Apply one instruction; the chunks to send (delay before each, bytes)."""
        self.requests.append(pkt)
        out: list[tuple[float, bytes]] = []
        if self.echo:
            out.append((0.0, pkt.to_bytes()))
        if self.garbage_before_next_reply:
            out.append((0.0, self.garbage_before_next_reply))
            self.garbage_before_next_reply = b""
        p, code = pkt.params, pkt.code
        if code == Instruction.SYNC_READ and len(p) >= 2:
            address, length = p[0], p[1]
            for servo_id in p[2:]:
                s = self._servos.get(servo_id)
                if s is not None and not s.faults.silent:
                    out.append(self._reply(s, bytes(s.mem[address : address + length])))
            return out
        if code == Instruction.SYNC_WRITE and len(p) >= 2:
            address, length = p[0], p[1]
            for k in range(2, len(p) - length, length + 1):
                s = self._servos.get(p[k])
                if s is not None:
                    s.write(address, p[k + 1 : k + 1 + length])
            return out
        for s in self._targets(pkt.servo_id):
            reply = pkt.servo_id != BROADCAST_ID or code == Instruction.PING
            level_ok = s.mem[8] != 0 or code in (Instruction.PING, Instruction.READ)
            data = b""
            new_id: int | None = None
            if code == Instruction.READ and len(p) == 2:
                data = bytes(s.mem[p[0] : p[0] + p[1]])
            elif code in (Instruction.WRITE, Instruction.REG_WRITE) and p:
                if code == Instruction.WRITE:
                    s.write(p[0], p[1:])
                    if p[0] <= 5 < p[0] + len(p) - 1:
                        new_id = p[5 - p[0] + 1]
                else:
                    s.pending_write = (p[0], p[1:])
                    s.mem[64] = 1
            elif code == Instruction.ACTION:
                if s.pending_write is not None:
                    s.write(*s.pending_write)
                    s.pending_write = None
                    s.mem[64] = 0
            elif code not in (Instruction.PING, Instruction.RESET):
                continue  # unknown instruction: a real servo stays quiet
            if reply and level_ok and not s.faults.silent:
                out.append(self._reply(s, data))
            if new_id is not None and new_id not in self._servos and new_id <= codec.MAX_SERVO_ID:
                del self._servos[s.servo_id]
                s.mem[5] = new_id
                self._servos[new_id] = s
        return out


def parse_ids(text: str) -> list[int]:
    ids = [int(x) for x in text.split(",") if x.strip()]
    if not ids or any(not 0 <= i <= codec.MAX_SERVO_ID for i in ids) or len(set(ids)) != len(ids):
        raise ValueError(f"bad servo ID list {text!r}: distinct integers 0..253, comma-separated")
    return ids


def serve_forever(ids: Sequence[int], models: Mapping[int, int] | None = None, echo: bool = False) -> int:
    """Print the pty path, serve until SIGINT/SIGTERM (the CLI and the bench subprocess use this)."""
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with FeetechEmulator(ids, models, echo) as emu:
        print(emu.path, flush=True)
        try:
            while not done.wait(0.2):
                pass
        except KeyboardInterrupt:
            pass
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uamflight.backends.feetech.emulator")
    parser.add_argument("--ids", default="11,32,13,1,2,3", help="comma-separated servo IDs")
    parser.add_argument("--echo", action="store_true", help="echo every request like some adapters do")
    args = parser.parse_args(argv)
    try:
        ids = parse_ids(args.ids)
    except ValueError as exc:
        print(f"emulator: {exc}", file=sys.stderr)
        return 2
    return serve_forever(ids, echo=args.echo)


if __name__ == "__main__":
    sys.exit(main())
