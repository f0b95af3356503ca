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

The pose streams (LOCAL_POSITION_NED and ATTITUDE_QUATERNION) are decoded here too: through MAVSDK each
cost a loopback datagram (it wakes MAVSDK's thread), a parse and a ctypes object on MAVSDK's callback
thread; MAVSDK's core fell from 2.7-3.5 % to 0.5-0.7 % of a core with this and encode.py (docs/cost.md).
MAVSDK still gets one of each every `POSE_FORWARD_EVERY_MS` of the autopilot's time, so its own view
(the local-position health flag it sets on LOCAL_POSITION_NED) stays alive.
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
MSG_ATTITUDE_QUATERNION, MSG_LOCAL_POSITION_NED = 31, 32
HIGHRES_IMU_LEN, ACTUATOR_OUTPUT_STATUS_LEN = 63, 140
ATTITUDE_QUATERNION_LEN, LOCAL_POSITION_NED_LEN = 48, 28
_IMU = struct.Struct("<Q12x3f")  # time_usec, (acc x3), gyro x y z: the rest is not read
_AOS = struct.Struct("<QI32f")
_ATT = struct.Struct("<I4f")  # time_boot_ms, q1..q4 (w x y z): the rates and offset are not read
_POS = struct.Struct("<I6f")  # time_boot_ms, x y z, vx vy vz
_SIGNED = 0x01  # incompat flag: a 13-byte signature follows the checksum
SAMPLE_IDS = frozenset({MSG_HIGHRES_IMU, MSG_ACTUATOR_OUTPUT_STATUS})
POSE_IDS = frozenset({MSG_ATTITUDE_QUATERNION, MSG_LOCAL_POSITION_NED})
DECODED_IDS = SAMPLE_IDS | POSE_IDS
AUTOPILOT_SYSID, AUTOPILOT_COMPID = 1, 1
MAX_DATAGRAM = 65_535
#: How often MAVSDK still gets a pose frame (per stream), on the frames' own time_boot_ms [ms]: enough
#: for its health flags, a tenth of the rate.
POSE_FORWARD_EVERY_MS = 200

GyroHandler = Callable[[int, float, float, float], None]  # time_usec, x (forward), y (right), z (down)
MotorHandler = Callable[[int, int, tuple[float, ...]], None]  # time_usec, active, actuator[32]
PositionHandler = Callable[[float, float, float, float, float, float], None]  # x y z [m], vx vy vz [m/s] NED
AttitudeHandler = Callable[[float, float, float, float], None]  # q w x y z (body FRD to NED)


@dataclass(frozen=True)
class SampleHandlers:
    """Where the app's own decoding delivers (the MAVSDK backend's store, on the loop)."""

    gyro: GyroHandler
    motors: MotorHandler
    position: PositionHandler
    attitude: AttitudeHandler


class SampleLink(Protocol):
    """A link the app owns for the direct sample path: this UDP one, or serial_link's."""

    stats: SplitterStats
    error: BaseException | None

    def open(self, loop: asyncio.AbstractEventLoop) -> str: ...

    def close(self) -> None: ...

    def send_to_autopilot(self, frame: bytes) -> bool:
        """A frame of the app's own (encode.py) out on the link; False: not sent (no peer yet, full)."""
        ...


@dataclass
class SplitterStats:
    datagrams_in: int = 0
    forwarded_to_mavsdk: int = 0
    forwarded_to_autopilot: int = 0
    sent_by_app: int = 0
    imu: int = 0
    motors: int = 0
    pose: int = 0
    pose_forwarded: int = 0
    bad_samples: int = 0


Taken = tuple[int, memoryview, memoryview]  # msg id, payload, the whole frame


def split_datagram(data: bytes) -> tuple[list[Taken], bytes]:
    """([(msg id, payload, frame)] of the autopilot's decoded messages, the datagram without them)."""
    samples: list[Taken] = []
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
        if msgid in DECODED_IDS and sysid == AUTOPILOT_SYSID and compid == AUTOPILOT_COMPID:
            samples.append((msgid, view[start : start + plen], view[i:end]))
            if kept_from < i:
                keep.append(data[kept_from:i])
            kept_from = end
        i = end
    if not samples:
        return samples, data
    if kept_from < n:
        keep.append(data[kept_from:])
    return samples, b"".join(keep)


class Decoder:
    """The decoded messages to their handlers; says which pose frames MAVSDK should still get."""

    def __init__(self, handlers: SampleHandlers, stats: SplitterStats) -> None:
        self.handlers = handlers
        self.stats = stats
        self._forwarded_ms: dict[int, int] = {}  # per pose stream, the time_boot_ms MAVSDK last got

    def take(self, msgid: int, payload: bytes | memoryview) -> tuple[bool, Exception | None]:
        """(forward the frame to MAVSDK as well, a handler's exception: a bug, for the owner)."""
        h, st = self.handlers, self.stats
        try:
            if msgid == MSG_HIGHRES_IMU:
                t_us, x, y, z = _IMU.unpack_from(_padded(payload, HIGHRES_IMU_LEN))
                st.imu += 1
                h.gyro(t_us, x, y, z)
                return False, None
            if msgid == MSG_ACTUATOR_OUTPUT_STATUS:
                t_us, active, *actuator = _AOS.unpack(_padded(payload, ACTUATOR_OUTPUT_STATUS_LEN))
                st.motors += 1
                h.motors(t_us, active, tuple(actuator))
                return False, None
            if msgid == MSG_LOCAL_POSITION_NED:
                t_ms, x, y, z, vx, vy, vz = _POS.unpack_from(_padded(payload, LOCAL_POSITION_NED_LEN))
                st.pose += 1
                h.position(x, y, z, vx, vy, vz)
            else:
                t_ms, qw, qx, qy, qz = _ATT.unpack_from(_padded(payload, ATTITUDE_QUATERNION_LEN))
                st.pose += 1
                h.attitude(qw, qx, qy, qz)
        except (ValueError, TypeError, IndexError, struct.error):
            st.bad_samples += 1  # MAVLink garbage: counted, never a crash of the loop
            return False, None
        except Exception as exc:
            return False, exc
        last_ms = self._forwarded_ms.get(msgid)
        # the autopilot's own clock, not ours; one that went back is a rebooted autopilot: forward at once
        if last_ms is not None and last_ms <= t_ms < last_ms + POSE_FORWARD_EVERY_MS:
            return False, None
        self._forwarded_ms[msgid] = t_ms
        st.pose_forwarded += 1
        return True, None


def _padded(payload: bytes | memoryview, full_len: int) -> bytes:
    # MAVLink 2 drops a payload's trailing zero bytes on the wire
    b = bytes(payload)
    return b if len(b) >= full_len else b + bytes(full_len - len(b))


class SampleSplitter:
    def __init__(self, host: str, port: int, handlers: SampleHandlers) -> None:
        self._host, self._port = host, port
        self._px4: socket.socket | None = None
        self._mavsdk: socket.socket | None = None
        self._px4_addr: tuple[str, int] | None = None
        self._mavsdk_addr: tuple[str, int] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.stats = SplitterStats()
        self._decoder = Decoder(handlers, self.stats)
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
            for msgid, payload, frame in samples:
                forward, exc = self._decoder.take(msgid, payload)
                if exc is not None:
                    self.error = exc
                    return
                if forward:
                    rest += frame
            if rest and send_to(mav, rest, self._mavsdk_addr):
                st.forwarded_to_mavsdk += 1

    def send_to_autopilot(self, frame: bytes) -> bool:
        if self._px4 is None or not send_to(self._px4, frame, self._px4_addr):
            return False
        self.stats.sent_by_app += 1
        return True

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
