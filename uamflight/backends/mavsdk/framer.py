"""MAVLink frames out of a byte stream (a serial autopilot link), each checked by its CRC.

A UDP datagram holds whole frames and the network's checksum has dropped a corrupted one; a serial
line delivers bytes, cut anywhere, and a flipped bit or a lost byte arrives as it is. So here every
frame is checked by its CRC (X.25 with the message's CRC_EXTRA byte) before it is trusted; bytes that
are not the start of a good frame are skipped one at a time until one is (resynchronisation), and
counted. A message id without a known CRC_EXTRA cannot be checked and is not believed: give the framer
the table of every dialect the autopilot speaks (pymavlink's `all`).

The CRC runs in C: MAVLink's X.25 is CRC-16/MCRF4XX, the bit-reflected form of `binascii.crc_hqx`
(CRC-CCITT), so reversing each byte's bits (`bytes.translate`) and the result's gives it. Pure: no I/O.
"""

from __future__ import annotations

import binascii
from collections.abc import Mapping
from dataclasses import dataclass

STX_V2, STX_V1 = 0xFD, 0xFE
_SIGNED = 0x01  # incompat flag: a 13-byte signature follows the checksum
_SIGNATURE_LEN = 13
#: what a frame needs before its length is known: v2 header 10 bytes, v1 6
_HEADER_V2, _HEADER_V1 = 10, 6
_REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))
_SHORT, _BAD, _UNKNOWN = object(), object(), object()


def x25_crc(data: bytes | bytearray | memoryview) -> int:
    """MAVLink's checksum (CRC-16/MCRF4XX, init 0xFFFF) of `data`."""
    c = binascii.crc_hqx(bytes(data).translate(_REV8), 0xFFFF)
    return (_REV8[c & 0xFF] << 8) | _REV8[c >> 8]


@dataclass(frozen=True, slots=True)
class Frame:
    msgid: int
    sysid: int
    compid: int
    payload: bytes  # as on the wire (MAVLink 2 drops trailing zero bytes)
    raw: bytes  # the whole frame, signature included


@dataclass
class FramerStats:
    frames: int = 0
    bytes_skipped: int = 0  # not the start of a good frame
    crc_errors: int = 0
    unknown: int = 0  # frame starts with an id whose CRC_EXTRA is not known: skipped


class StreamFramer:
    """Feed bytes as they come; get back the complete frames, in order."""

    def __init__(self, crc_extra: Mapping[int, int], max_buffer: int = 1 << 16) -> None:
        self._extra = crc_extra
        self._buf = bytearray()
        self._max = max_buffer
        self.stats = FramerStats()

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        out: list[Frame] = []
        i, n = 0, len(buf)
        st = self.stats
        while i < n:
            got = self._frame_at(i, n)
            if got is _SHORT:
                # Wait for the rest, unless a whole good frame starts inside what this one claims: then
                # this is a false start (a stray 0xFD claiming up to 267 bytes would hold the stream
                # back until they came, 47 ms at 57 600 baud).
                if not any(isinstance(self._frame_at(j, n), Frame) for j in range(i + 1, n)
                           if buf[j] in (STX_V2, STX_V1)):  # fmt: skip
                    break
                got = _BAD
            if got is _BAD or got is _UNKNOWN or isinstance(got, int):
                if isinstance(got, int):
                    st.crc_errors += 1
                elif got is _UNKNOWN:
                    st.unknown += 1
                i += 1
                st.bytes_skipped += 1
                continue
            assert isinstance(got, Frame)
            out.append(got)
            st.frames += 1
            i += len(got.raw)
        del buf[:i]
        if len(buf) > self._max:  # never: a frame is at most 280 bytes; a stream of garbage is dropped
            st.bytes_skipped += len(buf)
            buf.clear()
        return out

    def _frame_at(self, i: int, n: int) -> Frame | object | int:
        """The good frame starting at buf[i]; _SHORT (not all here yet), _BAD (no frame start: another
        byte, undefined flags), _UNKNOWN (an id without a CRC_EXTRA) or the CRC it failed (an int: damaged,
        or a false start)."""
        buf = self._buf
        stx = buf[i]
        if stx == STX_V2:
            if n - i < _HEADER_V2:
                return _SHORT
            if buf[i + 2] & ~_SIGNED:
                return _BAD
            plen = buf[i + 1]
            end = i + 12 + plen + (_SIGNATURE_LEN if buf[i + 2] & _SIGNED else 0)
            crc_at = i + 10 + plen
            msgid = buf[i + 7] | buf[i + 8] << 8 | buf[i + 9] << 16
            sysid, compid, start = buf[i + 5], buf[i + 6], i + 10
        elif stx == STX_V1:
            if n - i < _HEADER_V1:
                return _SHORT
            plen = buf[i + 1]
            end = i + 8 + plen
            crc_at = i + 6 + plen
            msgid, sysid, compid, start = buf[i + 5], buf[i + 3], buf[i + 4], i + 6
        else:
            return _BAD
        # An unknown id cannot be checked, so it is not believed (a stray 0xFD in garbage read as one
        # would swallow the good frames after it): give the table of every dialect the autopilot speaks.
        extra = self._extra.get(msgid)
        if extra is None:
            return _UNKNOWN
        if end > n:
            return _SHORT
        crc = x25_crc(buf[i + 1 : crc_at] + bytes((extra,)))
        if crc != (buf[crc_at] | buf[crc_at + 1] << 8):
            return crc
        return Frame(msgid, sysid, compid, bytes(buf[start:crc_at]), bytes(buf[i:end]))
