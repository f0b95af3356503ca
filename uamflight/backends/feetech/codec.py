"""Feetech STS packets as pure functions: build, parse, checksum, sign-magnitude, feedback decoding.

Frame (instruction and status alike): FF FF | ID | LEN | CODE | P1..Pn | CHK, LEN = n + 2,
CHK = ~(ID + LEN + CODE + sum(P)) & 0xFF. CODE is the instruction in a request, the error byte in a reply
(shared notes/feetech-protocol.md sections 1-2). No I/O here; the hot path is plain bytes arithmetic
(a numpy call per packet would cost more than the packet itself).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum, IntFlag

from uamflight.backends.feetech.registers import Register
from uamflight.errors import ServoChecksumError, ServoError, ServoProtocolError

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_SERVO_ID = 0xFD  # 253
MAX_LEN = 250  # the SDKs drop longer frames; a sync write of 6 servos is LEN 46
STATUS_OVERHEAD_BYTES = 6  # FF FF ID LEN ERR CHK


class Instruction(IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x0A
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


class StatusFlag(IntFlag):
    """Bits of the status-packet error byte and of register 65 (official SDK layout, not [CLI]'s)."""

    VOLTAGE = 0x01
    ANGLE = 0x02
    OVERHEAT = 0x04
    OVERCURRENT = 0x08
    OVERLOAD = 0x20


def flag_names(flags: int) -> tuple[str, ...]:
    """Names of the set status bits; unused bits are reported as bitN rather than dropped."""
    names = [f.name.lower() for f in StatusFlag if flags & f.value and f.name]
    known = sum(f.value for f in StatusFlag)
    names += [f"bit{b}" for b in range(8) if flags & ~known & (1 << b)]
    return tuple(names)


@dataclass(frozen=True, slots=True)
class Packet:
    """One frame. `code` is the instruction (request) or the error byte (reply)."""

    servo_id: int
    code: int
    params: bytes

    def to_bytes(self) -> bytes:
        return build_frame(self.servo_id, self.code, self.params)


# --- checksum and frames -----------------------------------------------------------------------------


def checksum(body: bytes | bytearray | memoryview) -> int:
    """~sum & 0xFF over ID, LEN, CODE and the parameters (not the FF FF header)."""
    return ~sum(body) & 0xFF


def build_frame(servo_id: int, code: int, params: bytes | bytearray = b"") -> bytes:
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ValueError(f"servo ID {servo_id} outside 0..254")
    length = len(params) + 2
    if length > MAX_LEN:
        raise ValueError(f"frame too long: LEN {length} > {MAX_LEN}")
    body = bytes((servo_id, length, code)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


def ping(servo_id: int) -> bytes:
    return build_frame(servo_id, Instruction.PING)


def read(servo_id: int, address: int, length: int) -> bytes:
    return build_frame(servo_id, Instruction.READ, bytes((address, length)))


def write(servo_id: int, address: int, data: bytes) -> bytes:
    return build_frame(servo_id, Instruction.WRITE, bytes((address,)) + data)


def reg_write(servo_id: int, address: int, data: bytes) -> bytes:
    return build_frame(servo_id, Instruction.REG_WRITE, bytes((address,)) + data)


def action(servo_id: int = BROADCAST_ID) -> bytes:
    return build_frame(servo_id, Instruction.ACTION)


def sync_read(address: int, length: int, servo_ids: Sequence[int]) -> bytes:
    """Request `length` bytes at `address` from each servo; they reply in request-ID order."""
    return build_frame(BROADCAST_ID, Instruction.SYNC_READ, bytes((address, length, *servo_ids)))


def sync_write(address: int, length: int, data_by_id: Mapping[int, bytes]) -> bytes:
    """One broadcast frame writing `length` bytes at `address` of each servo; no replies."""
    params = bytearray((address, length))
    for servo_id, data in data_by_id.items():
        if len(data) != length:
            raise ValueError(f"servo {servo_id}: {len(data)} data bytes, sync write needs {length}")
        params.append(servo_id)
        params += data
    return build_frame(BROADCAST_ID, Instruction.SYNC_WRITE, params)


def status(servo_id: int, error: int = 0, data: bytes = b"") -> bytes:
    return build_frame(servo_id, error, data)


def status_size(data_len: int) -> int:
    return STATUS_OVERHEAD_BYTES + data_len


def parse_frame(frame: bytes | bytearray) -> Packet:
    """Parse exactly one complete frame; raises ServoProtocolError / ServoChecksumError."""
    if len(frame) < STATUS_OVERHEAD_BYTES or frame[0] != 0xFF or frame[1] != 0xFF:
        raise ServoProtocolError(None, f"not a frame: {bytes(frame).hex(' ')}")
    servo_id, length = frame[2], frame[3]
    if length < 2 or len(frame) != length + 4:
        raise ServoProtocolError(servo_id, f"frame length {len(frame)} does not match LEN {length}")
    if checksum(frame[2:-1]) != frame[-1]:
        raise ServoChecksumError(servo_id)
    return Packet(servo_id, frame[4], bytes(frame[5:-1]))


class StreamParser:
    """Frames out of a byte stream that may hold garbage, partial frames and corrupt frames.

    `feed(data)` returns every complete item found so far: a `Packet`, or a `ServoError` instance
    (not raised) for a frame whose checksum failed. After a bad frame it drops one byte and searches
    the next FF FF header, so a real frame hidden behind garbage is still found.
    """

    __slots__ = ("_buf", "bad_frames", "discarded_bytes")

    def __init__(self) -> None:
        self._buf = bytearray()
        self.discarded_bytes = 0
        self.bad_frames = 0

    def reset(self) -> None:
        self._buf.clear()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes | bytearray = b"") -> list[Packet | ServoError]:
        buf = self._buf
        buf += data
        out: list[Packet | ServoError] = []
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # keep a trailing FF: it may be the first half of the next header
                keep = 1 if buf[-1:] == b"\xff" else 0
                self.discarded_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.discarded_bytes += start
                del buf[:start]
            if len(buf) < 4:
                return out
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF:  # FF FF FF ...: the header starts one byte later
                self.discarded_bytes += 1
                del buf[0]
                continue
            if servo_id > BROADCAST_ID or length < 2 or length > MAX_LEN:
                self.discarded_bytes += 2
                del buf[:2]
                continue
            end = length + 4
            if len(buf) < end:
                return out
            if checksum(buf[2 : end - 1]) != buf[end - 1]:
                self.bad_frames += 1
                out.append(ServoChecksumError(servo_id))
                self.discarded_bytes += 1
                del buf[0]
                continue
            out.append(Packet(servo_id, buf[4], bytes(buf[5 : end - 1])))
            del buf[:end]


# --- sign-magnitude and registers -------------------------------------------------------------------


def encode_sign_magnitude(value: int, sign_bit: int) -> int:
    """Sign bit set means minus the lower bits; |value| must fit below the sign bit."""
    magnitude = -value if value < 0 else value
    if magnitude >= 1 << sign_bit:
        raise ValueError(f"{value} does not fit a sign-magnitude field with sign bit {sign_bit}")
    return magnitude | (1 << sign_bit) if value < 0 else magnitude


def decode_sign_magnitude(raw: int, sign_bit: int) -> int:
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw >> sign_bit & 1 else magnitude


def encode_register(reg: Register, value: int) -> bytes:
    """A register value as its little-endian bytes, sign-encoded when the register is signed."""
    raw = value if reg.sign_bit is None else encode_sign_magnitude(value, reg.sign_bit)
    if not 0 <= raw <= reg.max_raw:
        raise ValueError(f"{reg.name}: {value} outside 0..{reg.max_raw}")
    return raw.to_bytes(reg.size, "little")


def decode_register(reg: Register, data: bytes | bytearray, offset: int = 0) -> int:
    raw = int.from_bytes(data[offset : offset + reg.size], "little")
    return raw if reg.sign_bit is None else decode_sign_magnitude(raw, reg.sign_bit)


#: 56..70: position, speed, load (u16), voltage, temperature, (65), status, moving, (68-69), current (u16).
#: One unpack, not eight index reads: six servos at 100 Hz, on the loop.
_FEEDBACK = struct.Struct("<HHHBBxBB2xH")


@dataclass(frozen=True, slots=True)
class Feedback:
    """Addresses 56-70 of one servo, in raw register units."""

    position_steps: int
    speed_steps_s: int
    load_permille: int
    voltage_dv: int
    temperature_c: int
    status: int
    moving: bool
    current_counts: int


def decode_feedback(data: bytes | bytearray) -> Feedback:
    """The 15-byte full-state block (56..70): positions are offsets from address 56."""
    if len(data) < 15:
        raise ServoProtocolError(None, f"feedback block has {len(data)} bytes, needs 15")
    pos, speed, load, volt, temp, status, moving, current = _FEEDBACK.unpack_from(data)
    return Feedback(
        -(pos & 0x7FFF) if pos & 0x8000 else pos,
        -(speed & 0x7FFF) if speed & 0x8000 else speed,
        -(load & 0x3FF) if load & 0x400 else load & 0x3FF,
        volt,
        temp,
        status,
        bool(moving),
        -(current & 0x7FFF) if current & 0x8000 else current,
    )


def encode_goal(position_steps: int, speed_steps_s: int, time_ms: int = 0) -> bytes:
    """Goal_Position, Goal_Time, Goal_Speed (42-47) as one 6-byte sync-write slot."""
    p = encode_sign_magnitude(position_steps, 15)
    t = encode_sign_magnitude(time_ms, 10)
    s = encode_sign_magnitude(speed_steps_s, 15)
    return bytes((p & 0xFF, p >> 8, t & 0xFF, t >> 8, s & 0xFF, s >> 8))


def parse_all(data: bytes | bytearray) -> list[Packet | ServoError]:
    """Every frame of a complete byte string (tests, the emulator's log)."""
    return StreamParser().feed(data)


def ids_of(items: Iterable[Packet | ServoError]) -> list[int]:
    return [p.servo_id for p in items if isinstance(p, Packet)]
