"""The one message the app sends itself on a link it owns: SET_POSITION_TARGET_LOCAL_NED, 20 Hz.

Through MavlinkDirect each setpoint was a call on the executor's thread, a JSON document built here and
parsed by MAVSDK's core, and a result handed back to the loop: about 1 % of a core on the bench's host
for 20 messages a second. With the direct sample path (splitter.py, serial_link.py) the app owns the
autopilot's socket or line, so it packs the frame with `struct` and sends it from there. It speaks as
MAVSDK's own system and component (PX4 answers nobody's setpoints: nothing to route back) with its own
sequence numbers; a second sequence from one sender only reads as lost packets in PX4's link counters.
MAVLink 2, unsigned, the payload's trailing zeros trimmed as the protocol says.
"""

from __future__ import annotations

import struct

from uamflight.backends.mavsdk.framer import x25_crc

MSG_SET_POSITION_TARGET_LOCAL_NED = 84
SET_POSITION_TARGET_LOCAL_NED_CRC_EXTRA = 143
_SPT = struct.Struct("<I11fHBBB")  # the wire order: time_boot_ms, x..yaw_rate, type_mask, targets, frame
_HEADER = struct.Struct("<BBBBBBBHB")  # stx, len, incompat, compat, seq, sysid, compid, msgid (24 bit)
STX_V2 = 0xFD
MAV_FRAME_LOCAL_NED = 1


class SetpointEncoder:
    """SET_POSITION_TARGET_LOCAL_NED frames from one sender, its sequence numbers counted here."""

    def __init__(self, sysid: int, compid: int, target_system: int = 1, target_component: int = 1) -> None:
        self.sysid, self.compid = sysid, compid
        self.target_system, self.target_component = target_system, target_component
        self._seq = 0

    def frame(
        self,
        type_mask: int,
        pos_ned_m: tuple[float, float, float],
        vel_ned_m_s: tuple[float, float, float],
        yaw_rad: float,
    ) -> bytes:
        payload = (
            _SPT.pack(
                0,
                *pos_ned_m,
                *vel_ned_m_s,
                0.0,
                0.0,
                0.0,
                yaw_rad,
                0.0,
                type_mask,
                self.target_system,
                self.target_component,
                MAV_FRAME_LOCAL_NED,
            ).rstrip(b"\x00")
            or b"\x00"
        )  # MAVLink 2 trims trailing zeros, but a payload keeps one byte
        msgid = MSG_SET_POSITION_TARGET_LOCAL_NED
        header = _HEADER.pack(
            STX_V2, len(payload), 0, 0, self._seq, self.sysid, self.compid, msgid & 0xFFFF, msgid >> 16
        )
        self._seq = (self._seq + 1) & 0xFF
        crc = x25_crc(header[1:] + payload + bytes((SET_POSITION_TARGET_LOCAL_NED_CRC_EXTRA,)))
        return header + payload + struct.pack("<H", crc)
