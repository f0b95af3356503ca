"""encode.py's setpoint frame against pymavlink's decoder: the CRC, the fields, the sequence numbers."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from uamflight.backends.mavsdk.encode import (
    MSG_SET_POSITION_TARGET_LOCAL_NED,
    SET_POSITION_TARGET_LOCAL_NED_CRC_EXTRA,
    SetpointEncoder,
)
from uamflight.backends.mavsdk.flight import MASK_POSITION_YAW, MASK_VELOCITY_YAW


def _decode(frame: bytes) -> mav.MAVLink_message:
    parser = mav.MAVLink(None)
    msgs = parser.parse_buffer(frame)
    assert msgs is not None and len(msgs) == 1  # a bad CRC would be dropped (or raise) here
    return msgs[0]


@pytest.mark.parametrize(
    ("mask", "pos", "vel", "yaw"),
    [
        (MASK_POSITION_YAW, (1.25, -0.5, -2.0), (0.0, 0.0, 0.0), 0.3),
        (MASK_VELOCITY_YAW, (0.0, 0.0, 0.0), (0.1, -0.2, 0.05), -1.5),
        (MASK_POSITION_YAW, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0),  # a payload of zeros, trimmed
    ],
)
def test_the_frame_is_what_pymavlink_reads(
    mask: int, pos: tuple[float, float, float], vel: tuple[float, float, float], yaw: float
) -> None:
    enc = SetpointEncoder(1, 195)
    m = _decode(enc.frame(mask, pos, vel, yaw))
    assert m.get_msgId() == MSG_SET_POSITION_TARGET_LOCAL_NED
    assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 195)
    assert (m.target_system, m.target_component, m.coordinate_frame, m.type_mask) == (1, 1, 1, mask)
    assert (m.x, m.y, m.z) == pytest.approx(pos) and (m.vx, m.vy, m.vz) == pytest.approx(vel)
    assert m.yaw == pytest.approx(yaw) and (m.afx, m.afy, m.afz, m.yaw_rate) == (0.0, 0.0, 0.0, 0.0)


def test_sequence_numbers_count_and_wrap() -> None:
    enc = SetpointEncoder(1, 195)
    seqs = [
        _decode(enc.frame(MASK_POSITION_YAW, (0.0, 0.0, -1.0), (0.0,) * 3, 0.0)).get_seq() for _ in range(258)
    ]
    assert seqs[:3] == [0, 1, 2] and seqs[255:] == [255, 0, 1]


def test_the_crc_extra_is_pymavlinks() -> None:
    assert (
        mav.MAVLink_set_position_target_local_ned_message.crc_extra == SET_POSITION_TARGET_LOCAL_NED_CRC_EXTRA
    )
