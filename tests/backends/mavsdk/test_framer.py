"""backends/mavsdk/framer.py: MAVLink frames out of a serial byte stream, each checked by its CRC."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v10 import common as mav1
from pymavlink.dialects.v20 import common as mav
from pymavlink.generator.mavcrc import x25crc

from uamflight.backends.mavsdk.framer import StreamFramer, x25_crc

CRC_EXTRA = {msgid: cls.crc_extra for msgid, cls in mav.mavlink_map.items()}


def _link(sysid: int = 1, compid: int = 1) -> mav.MAVLink:
    return mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def _frames(n: int, seed: int = 0) -> list[bytes]:
    rng = random.Random(seed)
    link = _link()
    out = []
    for k in range(n):
        kind = k % 4
        if kind == 0:
            msg = mav.MAVLink_highres_imu_message(k * 4000, 0.1, 0.2, -9.8, rng.uniform(-1, 1), 0.5, -0.25,
                                                  0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
        elif kind == 1:
            msg = mav.MAVLink_actuator_output_status_message(k * 10_000, 4, [rng.random() for _ in range(32)])
        elif kind == 2:
            msg = mav.MAVLink_heartbeat_message(2, 12, 129, 393216, 4, 3)
        else:
            msg = mav.MAVLink_attitude_message(k, 0.01, -0.02, 1.5, 0.0, 0.0, 0.0)
        out.append(bytes(msg.pack(link)))
    return out


def _chunks(data: bytes, rng: random.Random) -> list[bytes]:
    out, i = [], 0
    while i < len(data):
        k = rng.randint(1, 90)
        out.append(data[i : i + k])
        i += k
    return out


@given(st.binary(max_size=300))
def test_the_crc_is_mavlinks_x25(data: bytes) -> None:
    assert x25_crc(data) == x25crc(data).crc


def test_frames_cut_anywhere_come_out_whole_and_in_order() -> None:
    frames = _frames(200)
    framer = StreamFramer(CRC_EXTRA)
    got = []
    for chunk in _chunks(b"".join(frames), random.Random(1)):
        got += framer.feed(chunk)
    assert [f.raw for f in got] == frames
    assert [f.msgid for f in got[:4]] == [105, 375, 0, 30]
    assert framer.stats.bytes_skipped == 0 and framer.stats.crc_errors == 0 and framer.stats.frames == 200
    # the payload as on the wire, the autopilot's ids
    imu = mav.MAVLink_highres_imu_message.unpacker.unpack(got[0].payload.ljust(63, b"\0"))
    assert imu[0] == 0 and got[0].sysid == 1 and got[0].compid == 1


def test_garbage_between_frames_is_skipped_and_counted() -> None:
    rng = random.Random(2)
    frames = _frames(100)
    stream = b""
    garbage = 0
    for f in frames:
        junk = bytes(rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(rng.randint(0, 12)))
        stream += junk + f
        garbage += len(junk)
    framer = StreamFramer(CRC_EXTRA)
    got = [g for chunk in _chunks(stream, rng) for g in framer.feed(chunk)]
    assert [g.raw for g in got] == frames
    assert framer.stats.bytes_skipped == garbage


def test_a_damaged_frame_is_dropped_and_the_next_ones_kept() -> None:
    frames = _frames(12)
    flipped = bytearray(frames[4])
    flipped[15] ^= 0x10  # a bit flipped in the payload
    cut = frames[8][:20] + frames[8][21:]  # a byte lost
    stream = b"".join(frames[:4]) + bytes(flipped) + b"".join(frames[5:8]) + cut + b"".join(frames[9:])
    framer = StreamFramer(CRC_EXTRA)
    got = framer.feed(stream)
    assert [g.raw for g in got] == frames[:4] + frames[5:8] + frames[9:]
    assert framer.stats.crc_errors >= 2


def test_version_1_and_signed_frames() -> None:
    v1 = bytes(mav1.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3).pack(mav1.MAVLink(None, 1, 1)))
    signed_link = _link()
    signed_link.signing.secret_key = bytes(range(32))
    signed_link.signing.link_id = 1
    signed_link.signing.sign_outgoing = True
    signed = bytes(mav.MAVLink_attitude_message(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(signed_link))
    assert v1[0] == 0xFE and signed[2] & 0x01
    framer = StreamFramer(CRC_EXTRA)
    got = framer.feed(v1 + signed + v1)
    assert [g.raw for g in got] == [v1, signed, v1]
    assert [g.msgid for g in got] == [0, 30, 0]


def test_a_message_without_a_known_crc_is_not_believed() -> None:
    """Nothing to check it by: a stray 0xFD in garbage read as such a frame would swallow good ones."""
    frames = _frames(8)
    unknown = bytearray(frames[2])  # a HEARTBEAT frame given an id nobody knows
    unknown[7:10] = (60_000).to_bytes(3, "little")
    framer = StreamFramer(CRC_EXTRA)
    got = framer.feed(b"".join(frames[:2]) + bytes(unknown) + b"".join(frames[2:]))
    assert [g.raw for g in got] == frames and framer.stats.unknown >= 1
    stray = bytes([0xFD, 30, 0, 0, 0, 1, 1]) + (70_000).to_bytes(3, "little")
    framer = StreamFramer(CRC_EXTRA)
    assert [g.raw for g in framer.feed(stray + b"".join(frames))] == frames
    assert framer.stats.bytes_skipped == len(stray)


def test_a_false_start_claiming_a_long_frame_does_not_hold_the_good_ones_back() -> None:
    """A stray 0xFD whose "length" is 255: the good frame after it comes out at once, not 267 bytes on."""
    frames = _frames(2)
    heartbeat_v2 = bytes(mav.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3).pack(_link()))
    stray = bytes([0xFD, 255, 0, 0, 0, 1, 1, 30, 0, 0])  # claims an ATTITUDE of 255 bytes
    framer = StreamFramer(CRC_EXTRA)
    assert [g.raw for g in framer.feed(stray + heartbeat_v2)] == [heartbeat_v2]
    assert [g.raw for g in framer.feed(frames[0])] == [frames[0]]
    # and a real frame cut short is waited for
    assert framer.feed(frames[1][:30]) == []
    assert [g.raw for g in framer.feed(frames[1][30:])] == [frames[1]]
