"""Byte-exact packets from the protocol notes, sign-magnitude per register, and parser fuzzing."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.codec import Instruction, Packet, StreamParser
from uamflight.errors import ServoChecksumError, ServoError, ServoProtocolError


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def test_ping_request_and_reply_match_the_protocol_example() -> None:
    assert codec.ping(1) == h("FF FF 01 02 01 FB")
    assert codec.status(1, 0) == h("FF FF 01 02 00 FC")
    assert codec.parse_frame(h("FF FF 01 02 00 FC")) == Packet(1, 0, b"")


def test_sync_read_matches_the_protocol_example() -> None:
    assert codec.sync_read(0x38, 8, [1, 2]) == h("FF FF FE 06 82 38 08 01 02 36")


def test_read_write_frames() -> None:
    # READ 2 bytes at 56 from ID 1: ~(01+04+02+38+02) = ~0x41 = 0xBE
    assert codec.read(1, 56, 2) == h("FF FF 01 04 02 38 02 BE")
    # WRITE goal position 2048 (00 08) to ID 1 at 42: ~(01+05+03+2A+00+08) = ~0x3B = 0xC4
    assert codec.write(1, 42, b"\x00\x08") == h("FF FF 01 05 03 2A 00 08 C4")
    assert codec.reg_write(1, 42, b"\x00\x08")[4] == Instruction.REG_WRITE
    assert codec.action() == h("FF FF FE 02 05 FA")


def test_sync_write_layout() -> None:
    frame = codec.sync_write(42, 2, {1: b"\x00\x08", 2: b"\xff\x0f"})
    # LEN = (L + 1) * n + 4 = 10
    assert frame[:7] == h("FF FF FE 0A 83 2A 02")
    assert frame[7:13] == h("01 00 08 02 FF 0F")
    assert frame[-1] == codec.checksum(frame[2:-1])
    with pytest.raises(ValueError, match="sync write needs 2"):
        codec.sync_write(42, 2, {1: b"\x00"})


def test_parse_frame_rejects_bad_checksum_and_length() -> None:
    with pytest.raises(ServoChecksumError):
        codec.parse_frame(h("FF FF 01 02 00 FD"))
    with pytest.raises(ServoProtocolError):
        codec.parse_frame(h("FF FF 01 03 00 FC"))


def test_status_flags() -> None:
    assert codec.flag_names(0x01 | 0x20) == ("voltage", "overload")
    assert codec.flag_names(0x08) == ("overcurrent",)
    assert codec.flag_names(0x40) == ("bit6",)
    assert codec.flag_names(0) == ()


SIGNED = [r for r in regs.CONTROL_TABLE.values() if r.sign_bit is not None]


@pytest.mark.parametrize("reg", SIGNED, ids=[r.name for r in SIGNED])
def test_sign_magnitude_round_trip_per_register(reg: regs.Register) -> None:
    assert reg.sign_bit is not None
    top = (1 << reg.sign_bit) - 1
    for value in (0, 1, -1, top, -top, top // 3, -(top // 3)):
        data = codec.encode_register(reg, value)
        assert len(data) == reg.size
        assert codec.decode_register(reg, data) == value
    # the sign is the register's own bit, not bit 15 of every register
    assert codec.encode_register(reg, -1) == ((1 << reg.sign_bit) | 1).to_bytes(reg.size, "little")
    with pytest.raises(ValueError):
        codec.encode_register(reg, top + 1)


def test_sign_bits_of_the_notes() -> None:
    assert regs.PRESENT_LOAD.sign_bit == 10
    assert regs.HOMING_OFFSET.sign_bit == 11
    assert regs.GOAL_POSITION.sign_bit == 15
    assert codec.decode_register(regs.PRESENT_LOAD, h("F4 05")) == -500  # 0x05F4 = 0x400 | 500
    assert codec.decode_register(regs.PRESENT_POSITION, h("00 88")) == -2048


def test_decode_feedback_offsets() -> None:
    block = bytearray(15)
    block[0:2] = codec.encode_register(regs.PRESENT_POSITION, -100)
    block[2:4] = codec.encode_register(regs.PRESENT_SPEED, 250)
    block[4:6] = codec.encode_register(regs.PRESENT_LOAD, -300)
    block[6], block[7], block[9], block[10] = 121, 41, 0x20, 1
    block[13:15] = codec.encode_register(regs.PRESENT_CURRENT, -77)
    fb = codec.decode_feedback(block)
    assert (fb.position_steps, fb.speed_steps_s, fb.load_permille) == (-100, 250, -300)
    assert (fb.voltage_dv, fb.temperature_c, fb.status, fb.moving, fb.current_counts) == (
        121,
        41,
        0x20,
        True,
        -77,
    )
    assert regs.FEEDBACK_LENGTH == 15 and regs.GOAL_LENGTH == 6


def test_encode_goal() -> None:
    assert codec.encode_goal(-2048, 500, 0) == h("00 88 00 00 F4 01")


def test_model_names() -> None:
    assert regs.model_name(777) == "STS3215"
    assert regs.model_name(2825) == "STS3250"
    assert regs.model_name(2057) == "STS3235"
    assert regs.model_name(1234) == "unknown(1234)"


def test_lookup() -> None:
    assert regs.lookup("present-position") is regs.PRESENT_POSITION
    assert regs.lookup("42") is regs.GOAL_POSITION
    with pytest.raises(KeyError):
        regs.lookup("nope")


# --- streaming parser ---------------------------------------------------------------------------------

packets = st.builds(
    Packet,
    st.integers(0, 0xFD),
    st.integers(0, 0xFF),
    st.binary(max_size=40),
)


def _no_header(data: bytes) -> bool:
    return b"\xff\xff" not in data


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300), st.lists(st.integers(1, 40), max_size=8))
def test_parser_on_any_bytes_yields_only_valid_packets_or_typed_errors(data: bytes, cuts: list[int]) -> None:
    parser = StreamParser()
    pos = 0
    items = []
    for c in [*cuts, len(data)]:
        items += parser.feed(data[pos : pos + c])
        pos += c
    items += parser.feed(data[pos:])
    for item in items:
        if isinstance(item, Packet):
            assert item.to_bytes() in data  # a recovered frame really was in the stream, checksum and all
        else:
            assert isinstance(item, ServoError)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(st.binary(max_size=30).filter(_no_header), packets), min_size=1, max_size=6),
    st.binary(max_size=30).filter(_no_header),
    st.integers(1, 17),
)
def test_parser_recovers_every_packet_embedded_in_noise(
    chunks: list[tuple[bytes, Packet]], tail: bytes, chunk_size: int
) -> None:
    stream = b"".join(noise + pkt.to_bytes() for noise, pkt in chunks) + tail
    parser = StreamParser()
    found: list[Packet] = []
    for k in range(0, len(stream), chunk_size):
        found += [p for p in parser.feed(stream[k : k + chunk_size]) if isinstance(p, Packet)]
    assert found == [pkt for _, pkt in chunks]


def test_parser_reports_corrupt_frame_and_finds_the_next_one() -> None:
    bad = bytearray(codec.status(1, 0, b"\x01\x02"))
    bad[-1] ^= 0xFF
    good = codec.status(2, 0, b"\x03")
    items = StreamParser().feed(b"\x00\xff" + bytes(bad) + good)
    assert isinstance(items[0], ServoChecksumError) and items[0].servo_id == 1
    assert items[-1] == Packet(2, 0, b"\x03")
