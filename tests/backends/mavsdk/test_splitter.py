"""The app-owned UDP link's frame splitter (sample_path: direct) against pymavlink's own encoder: the
two sample messages decoded to pymavlink's values, every other frame forwarded byte for byte."""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v10 import common as mav1
from pymavlink.dialects.v20 import common as mav2

from uamflight.backends.mavsdk.splitter import (
    _AOS,
    _ATT,
    _IMU,
    _POS,
    ACTUATOR_OUTPUT_STATUS_LEN,
    ATTITUDE_QUATERNION_LEN,
    HIGHRES_IMU_LEN,
    LOCAL_POSITION_NED_LEN,
    MSG_ACTUATOR_OUTPUT_STATUS,
    MSG_ATTITUDE_QUATERNION,
    MSG_HIGHRES_IMU,
    MSG_LOCAL_POSITION_NED,
    Decoder,
    SampleHandlers,
    SplitterStats,
    _padded,
    split_datagram,
)


def _link(sysid: int = 1, compid: int = 1, v1: bool = False) -> mav2.MAVLink:
    m = (mav1 if v1 else mav2).MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return m


def _imu(link: mav2.MAVLink, t_us: int, gyro: tuple[float, float, float]) -> bytes:
    msg = mav2.MAVLink_highres_imu_message(
        t_us, 0.1, -0.2, -9.81, *gyro, 0, 0, 0, 1013.0, 0, 0, 25.0, 0xFFFF, 0
    )
    return bytes(msg.pack(link))


def _aos(link: mav2.MAVLink, t_us: int, outputs: list[float]) -> bytes:
    msg = mav2.MAVLink_actuator_output_status_message(
        t_us, len(outputs), outputs + [0.0] * (32 - len(outputs))
    )
    return bytes(msg.pack(link))


def _heartbeat(link: mav2.MAVLink) -> bytes:
    return bytes(mav2.MAVLink_heartbeat_message(2, 12, 129, 393216, 4, 3).pack(link))


def test_highres_imu_decodes_to_pymavlinks_values() -> None:
    frame = _imu(_link(), 123_456_789, (0.01, -0.25, 1.5))
    samples, rest = split_datagram(frame)
    assert rest == b"" and len(samples) == 1 and samples[0][0] == MSG_HIGHRES_IMU
    t_us, x, y, z = _IMU.unpack_from(_padded(samples[0][1], HIGHRES_IMU_LEN))
    ref = mav2.MAVLink(None).decode(bytearray(frame))
    assert t_us == ref.time_usec == 123_456_789
    assert (x, y, z) == (ref.xgyro, ref.ygyro, ref.zgyro)


def test_a_truncated_payload_is_padded_with_its_zeros() -> None:
    # MAVLink 2 drops trailing zero bytes: four motors of 32 leave the rest of the array off the wire
    frame = _aos(_link(), 42, [1100.0, 1200.0, 1300.0, 1400.0])
    assert len(frame) < 12 + ACTUATOR_OUTPUT_STATUS_LEN
    samples, _ = split_datagram(frame)
    t_us, active, *actuator = _AOS.unpack(_padded(samples[0][1], ACTUATOR_OUTPUT_STATUS_LEN))
    assert (t_us, active) == (42, 4)
    assert actuator[:4] == [1100.0, 1200.0, 1300.0, 1400.0] and not any(actuator[4:])


def test_other_frames_in_one_datagram_are_forwarded_byte_for_byte() -> None:
    link = _link()
    hb, imu, aos, hb2 = (
        _heartbeat(link),
        _imu(link, 1, (0.0, 0.0, 0.1)),
        _aos(link, 2, [1500.0] * 4),
        _heartbeat(link),
    )
    samples, rest = split_datagram(hb + imu + aos + hb2)
    assert [m for m, _, _ in samples] == [MSG_HIGHRES_IMU, MSG_ACTUATOR_OUTPUT_STATUS]
    assert rest == hb + hb2
    only_hb, rest = split_datagram(hb)
    assert only_hb == [] and rest == hb  # nothing to take: the datagram as it came


def test_someone_elses_samples_and_mavlink_1_frames() -> None:
    other = _imu(_link(sysid=42), 5, (0.0, 0.0, 0.0))  # a second vehicle's IMU is not ours
    assert split_datagram(other) == ([], other)
    v1 = bytes(mav1.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3).pack(_link(v1=True)))
    imu = _imu(_link(), 7, (0.3, 0.2, 0.1))
    samples, rest = split_datagram(v1 + imu)
    assert len(samples) == 1 and rest == v1


def test_a_signed_frame_is_skipped_whole() -> None:
    link = _link()
    imu = bytearray(_imu(link, 9, (0.5, 0.0, 0.0)))
    imu[2] |= 0x01  # incompat: signed, 13 signature bytes follow the checksum
    signed = bytes(imu) + bytes(range(13))
    hb = _heartbeat(link)
    samples, rest = split_datagram(signed + hb)
    assert len(samples) == 1 and rest == hb


@pytest.mark.parametrize("cut", [1, 5, 11, 30])
def test_a_frame_cut_short_goes_to_mavsdk_as_it_came(cut: int) -> None:
    link = _link()
    hb, imu = _heartbeat(link), _imu(link, 3, (0.0, 0.1, 0.0))
    data = hb + imu[:cut]
    samples, rest = split_datagram(data)
    assert samples == [] and rest == data


def test_garbage_before_a_frame_is_forwarded_not_parsed() -> None:
    data = b"\x00\x01junk" + _imu(_link(), 3, (0.0, 0.1, 0.0))
    assert split_datagram(data) == ([], data)
    with pytest.raises(struct.error):
        _AOS.unpack(b"\x00" * 10)  # what the splitter counts as a bad sample


def test_the_pose_decodes_to_pymavlinks_values_and_mavsdk_still_gets_some() -> None:
    link = _link()
    pos = bytes(mav2.MAVLink_local_position_ned_message(1000, 1.5, -2.25, -0.8, 0.1, 0.0, -0.3).pack(link))
    att = bytes(
        mav2.MAVLink_attitude_quaternion_message(1000, 0.9, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03, [0.0] * 4).pack(
            link
        )
    )
    got: list[tuple[str, tuple[float, ...]]] = []
    handlers = SampleHandlers(
        gyro=lambda *a: got.append(("gyro", a)),
        motors=lambda *a: got.append(("motors", a)),
        position=lambda *a: got.append(("position", a)),
        attitude=lambda *a: got.append(("attitude", a)),
    )
    st = SplitterStats()
    decoder = Decoder(handlers, st)
    hb = _heartbeat(link)
    samples, rest = split_datagram(pos + att + hb)
    assert rest == hb and [m for m, _, _ in samples] == [MSG_LOCAL_POSITION_NED, MSG_ATTITUDE_QUATERNION]
    assert bytes(samples[0][2]) == pos and bytes(samples[1][2]) == att  # the whole frames, to forward
    forwards = [decoder.take(m, payload) for m, payload, _ in samples]
    assert forwards == [(True, None), (True, None)]  # the first of each stream goes to MAVSDK as well
    rp, ra = mav2.MAVLink(None).decode(bytearray(pos)), mav2.MAVLink(None).decode(bytearray(att))
    assert got == [
        ("position", (rp.x, rp.y, rp.z, rp.vx, rp.vy, rp.vz)),
        ("attitude", (ra.q1, ra.q2, ra.q3, ra.q4)),
    ]
    assert [decoder.take(m, payload) for m, payload, _ in samples] == [(False, None), (False, None)]
    assert st.pose == 4 and st.pose_forwarded == 2
    # paced on the frames' own time_boot_ms: 199 ms later still not, 200 ms later again, and a rebooted
    # autopilot's clock (back near zero) at once
    for t_ms, forwarded in ((1199, False), (1200, True), (1300, False), (5, True), (100, False)):
        frame = bytes(mav2.MAVLink_local_position_ned_message(t_ms, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0).pack(link))
        (_, payload, _), *_ = split_datagram(frame)[0]
        assert decoder.take(MSG_LOCAL_POSITION_NED, payload) == (forwarded, None), t_ms
    assert _POS.size <= LOCAL_POSITION_NED_LEN == mav2.MAVLink_local_position_ned_message.unpacker.size
    assert _ATT.size <= ATTITUDE_QUATERNION_LEN == mav2.MAVLink_attitude_quaternion_message.unpacker.size
    assert (MSG_LOCAL_POSITION_NED, MSG_ATTITUDE_QUATERNION) == (
        mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mav2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    )


def test_the_hand_typed_message_ids_and_lengths_are_pymavlinks() -> None:
    """The drone does not import pymavlink (its decode is ~20x slower than two struct calls): the ids,
    lengths and stopped-stream table it types by hand are checked against pymavlink's dialect here."""
    from uamflight.config.px4_streams import UNUSED_ONBOARD_STREAMS

    assert MSG_HIGHRES_IMU == mav2.MAVLINK_MSG_ID_HIGHRES_IMU
    assert MSG_ACTUATOR_OUTPUT_STATUS == mav2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
    assert mav2.MAVLink_highres_imu_message.unpacker.size == HIGHRES_IMU_LEN
    assert (
        ACTUATOR_OUTPUT_STATUS_LEN == mav2.MAVLink_actuator_output_status_message.unpacker.size == _AOS.size
    )
    unknown = set()
    for name, msg_id in UNUSED_ONBOARD_STREAMS.items():
        ref = getattr(mav2, f"MAVLINK_MSG_ID_{name}", None)
        if ref is None:
            unknown.add(name)
        else:
            assert ref == msg_id, name
    # pymavlink 2.4.50's common.xml predates these two (MAVLink's common.xml: ESC_INFO 290, ESC_STATUS 291)
    assert unknown == {"ESC_INFO", "ESC_STATUS"}
