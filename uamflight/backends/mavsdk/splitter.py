"""The autopilot's UDP link, owned by the app: the high-rate samples decoded here, the rest to MAVSDK.

`flight.sample_path: direct`. HIGHRES_IMU (250 Hz) and ACTUATOR_OUTPUT_STATUS (100 Hz) are three
quarters of what PX4 sends on our link. Through MAVSDK each is parsed by its C++ core, handed to a
Python callback on its callback thread (ctypes, a new object per message) and then to the loop
(`inbox.py`); that was about half of `uamflight run`'s CPU. Here the loop reads the autopilot's
datagrams itself (`add_reader`, every datagram that is there per wake-up), unpacks the two messages'
few fields with `struct`, and forwards every other MAVLink frame, unchanged, to MAVSDK over loopback;
what MAVSDK sends goes back to the autopilot from the same socket, so PX4 sees one peer as before.

MAVSDK connects with `udpout://127.0.0.1:<our port>`: it sends first (its heartbeat at once), so we
learn its address without a port to agree on. The autopilot's address is learned from its datagrams.
Frames are not CRC-checked: UDP's own checksum drops a corrupted datagram; a frame cut short ends the
datagram's parse (the rest is forwarded as it came, for MAVSDK to judge). Only the autopilot's
(system 1, component 1) samples are decoded; anyone else's are forwarded like any other message.
"""

from __future__ import annotations

import asyncio
import socket
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Protocol

STX_V2, STX_V1 = 0xFD, 0xFE
MSG_HIGHRES_IMU, MSG_ACTUATOR_OUTPUT_STATUS = 105, 375
HIGHRES_IMU_LEN, ACTUATOR_OUTPUT_STATUS_LEN = 63, 140
_IMU = struct.Struct("<Q12x3f")  # time_usec, (acc x3), gyro x y z: the rest is not read
_AOS = struct.Struct("<QI32f")
_SIGNED = 0x01  # incompat flag: a 13-byte signature follows the checksum
SAMPLE_IDS = frozenset({MSG_HIGHRES_IMU, MSG_ACTUATOR_OUTPUT_STATUS})
AUTOPILOT_SYSID, AUTOPILOT_COMPID = 1, 1
MAX_DATAGRAM = 65_535

GyroHandler = Callable[[int, float, float, float], None]  # time_usec, x (forward), y (right), z (down)
MotorHandler = Callable[[int, int, tuple[float, ...]], None]  # time_usec, active, actuator[32]


class SampleLink(Protocol):
    """A link the app owns for the direct sample path: this UDP one, or serial_link's."""

    stats: SplitterStats
    error: BaseException | None

    def open(self, loop: asyncio.AbstractEventLoop) -> str: ...

    def close(self) -> None: ...


@dataclass
class SplitterStats:
    datagrams_in: int = 0
    forwarded_to_mavsdk: int = 0
    forwarded_to_autopilot: int = 0
    imu: int = 0
    motors: int = 0
    bad_samples: int = 0


def split_datagram(data: bytes) -> tuple[list[tuple[int, memoryview]], bytes]:
    """([(msg id, payload)] of the autopilot's sample messages, the datagram without them)."""
    samples: list[tuple[int, memoryview]] = []
    keep: list[bytes] = []
    view = memoryview(data)
    i, n = 0, len(data)
    kept_from = 0
    while i < n:
        stx = data[i]
        if stx == STX_V2 and i + 10 <= n:
            plen = data[i + 1]
            end = i + 12 + plen + (13 if data[i + 2] & _SIGNED else 0)
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            sysid, compid, start = data[i + 5], data[i + 6], i + 10
        elif stx == STX_V1 and i + 6 <= n:
            plen = data[i + 1]
            end = i + 8 + plen
            msgid, sysid, compid, start = data[i + 5], data[i + 3], data[i + 4], i + 6
        else:
            break  # not a frame start (or cut): the rest goes to MAVSDK as it came
        if end > n:
            break
        if msgid in SAMPLE_IDS and sysid == AUTOPILOT_SYSID and compid == AUTOPILOT_COMPID:
            samples.append((msgid, view[start : start + plen]))
            if kept_from < i:
                keep.append(data[kept_from:i])
            kept_from = end
        i = end
    if not samples:
        return samples, data
    if kept_from < n:
        keep.append(data[kept_from:])
    return samples, b"".join(keep)


def _padded(payload: bytes | memoryview, full_len: int) -> bytes:
    # MAVLink 2 drops a payload's trailing zero bytes on the wire
    b = bytes(payload)
    return b if len(b) >= full_len else b + bytes(full_len - len(b))


def decode_sample(
    msgid: int,
    payload: bytes | memoryview,
    on_gyro: GyroHandler,
    on_motors: MotorHandler,
    st: SplitterStats,
) -> Exception | None:
    """One sample message to its handler; a handler's exception returned (a bug, for the owner)."""
    try:
        if msgid == MSG_HIGHRES_IMU:
            t_us, x, y, z = _IMU.unpack_from(_padded(payload, HIGHRES_IMU_LEN))
            st.imu += 1
            on_gyro(t_us, x, y, z)
        else:
            t_us, active, *actuator = _AOS.unpack(_padded(payload, ACTUATOR_OUTPUT_STATUS_LEN))
            st.motors += 1
            on_motors(t_us, active, tuple(actuator))
    except (ValueError, TypeError, IndexError, struct.error):
        st.bad_samples += 1  # MAVLink garbage: counted, never a crash of the loop
    except Exception as exc:
        return exc
    return None


class SampleSplitter:
    def __init__(self, host: str, port: int, on_gyro: GyroHandler, on_motors: MotorHandler) -> None:
        self._host, self._port = host, port
        self._on_gyro, self._on_motors = on_gyro, on_motors
        self._px4: socket.socket | None = None
        self._mavsdk: socket.socket | None = None
        self._px4_addr: tuple[str, int] | None = None
        self._mavsdk_addr: tuple[str, int] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.stats = SplitterStats()
        self.error: BaseException | None = None  # a handler's bug, for the owner's task to raise

    def open(self, loop: asyncio.AbstractEventLoop) -> str:
        """Bind both sockets and start reading; the URL MAVSDK must connect with."""
        px4 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        px4.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        px4.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)  # a stalled loop must not drop gyro
        try:
            px4.bind((self._host, self._port))
        except OSError:
            px4.close()
            raise
        px4.setblocking(False)
        mav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        mav.bind(("127.0.0.1", 0))
        mav.setblocking(False)
        self._px4, self._mavsdk, self._loop = px4, mav, loop
        loop.add_reader(px4.fileno(), self._from_autopilot)
        loop.add_reader(mav.fileno(), self._from_mavsdk)
        return f"udpout://127.0.0.1:{mav.getsockname()[1]}"

    def close(self) -> None:
        for s in (self._px4, self._mavsdk):
            if s is not None:
                if self._loop is not None and not self._loop.is_closed():
                    self._loop.remove_reader(s.fileno())
                s.close()
        self._px4 = self._mavsdk = None

    def _from_autopilot(self) -> None:
        px4, mav, st = self._px4, self._mavsdk, self.stats
        assert px4 is not None and mav is not None
        for data, addr in receive_all(px4):
            st.datagrams_in += 1
            self._px4_addr = addr
            samples, rest = split_datagram(data)
            for msgid, payload in samples:
                exc = decode_sample(msgid, payload, self._on_gyro, self._on_motors, st)
                if exc is not None:
                    self.error = exc
                    return
            if rest and send_to(mav, rest, self._mavsdk_addr):
                st.forwarded_to_mavsdk += 1

    def _from_mavsdk(self) -> None:
        px4, mav, st = self._px4, self._mavsdk, self.stats
        assert px4 is not None and mav is not None
        for data, addr in receive_all(mav):
            self._mavsdk_addr = addr
            if send_to(px4, data, self._px4_addr):
                st.forwarded_to_autopilot += 1


def receive_all(sock: socket.socket) -> Iterator[tuple[bytes, tuple[str, int]]]:
    """Every datagram waiting on a non-blocking socket (one wake-up reads them all)."""
    while True:
        try:
            yield sock.recvfrom(MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return


def send_to(sock: socket.socket, data: bytes, addr: tuple[str, int] | None) -> bool:
    """Send if the peer is known; a full socket buffer (the peer stuck) loses it, as a real link would."""
    if addr is None:
        return False
    try:
        sock.sendto(data, addr)
    except (BlockingIOError, InterruptedError):
        return False
    return True
