"""Fuzzed byte streams into the Feetech codec and into the bus against the emulator.

The parser only ever yields valid packets or `ServoError` items (never raises); its counters grow with
what it drops. The bus, fed garbage ahead of a reply, returns the right reply or raises a typed
`ServoError`, counts it, and keeps working for the next transaction.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uamflight.backends.feetech import codec
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.feetech.codec import Packet, StreamParser
from uamflight.backends.feetech.emulator import FeetechEmulator
from uamflight.errors import ServoChecksumError, ServoError, ServoProtocolError, ServoTimeout

NO_FF = st.binary(max_size=40).map(lambda b: bytes(x for x in b if x != 0xFF))
FRAMES = st.builds(
    codec.build_frame,
    st.integers(0, codec.BROADCAST_ID),
    st.integers(0, 255),
    st.binary(max_size=40),
)


@settings(max_examples=1000, deadline=None)
@given(data=st.binary(max_size=600), chunk=st.integers(1, 64))
def test_parser_yields_only_packets_or_servo_errors(data: bytes, chunk: int) -> None:
    parser = StreamParser()
    items: list[object] = []
    for i in range(0, len(data), chunk):
        items += parser.feed(data[i : i + chunk])
    bad = 0
    for item in items:
        assert isinstance(item, (Packet, ServoError)), type(item)
        if isinstance(item, Packet):
            assert item.to_bytes() in data  # a packet is a valid frame that was really on the wire
        else:
            bad += 1
    assert parser.bad_frames == bad
    assert parser.pending <= max(len(data), 0)
    assert parser.discarded_bytes >= 0


@settings(max_examples=500, deadline=None)
@given(parts=st.lists(st.tuples(NO_FF, FRAMES), min_size=1, max_size=8), chunk=st.integers(1, 17))
def test_every_valid_frame_behind_garbage_is_found(parts: list[tuple[bytes, bytes]], chunk: int) -> None:
    stream = b"".join(g + f for g, f in parts)
    parser = StreamParser()
    items: list[Packet | ServoError] = []
    for i in range(0, len(stream), chunk):
        items += parser.feed(stream[i : i + chunk])
    found = [p.to_bytes() for p in items if isinstance(p, Packet)]
    assert found == [f for _, f in parts]
    assert parser.discarded_bytes == sum(len(g) for g, _ in parts)


@settings(max_examples=500, deadline=None)
@given(frame=FRAMES, flip=st.integers(2, 200), xor=st.integers(1, 255))
def test_a_corrupted_frame_is_a_typed_error_and_is_counted(frame: bytes, flip: int, xor: int) -> None:
    raw = bytearray(frame)
    i = 2 + flip % (len(raw) - 2)  # any byte after the header
    raw[i] ^= xor
    parser = StreamParser()
    items = parser.feed(bytes(raw))
    assert all(isinstance(x, (Packet, ServoError)) for x in items)
    # One changed byte breaks the checksum or the length: the frame is never taken for valid.
    assert frame not in [p.to_bytes() for p in items if isinstance(p, Packet)]
    with pytest.raises((ServoChecksumError, ServoProtocolError)):
        codec.parse_frame(bytes(raw))


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=300))
def test_parse_frame_accepts_a_frame_or_raises_a_typed_error(data: bytes) -> None:
    try:
        p = codec.parse_frame(data)
    except (ServoChecksumError, ServoProtocolError):
        return
    assert p.to_bytes() == data


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=40))
def test_feedback_decoding_of_short_or_random_blocks(data: bytes) -> None:
    try:
        fb = codec.decode_feedback(data)
    except ServoProtocolError:
        assert len(data) < 15
        return
    assert -32767 <= fb.position_steps <= 32767


# --- the bus against the emulator ---------------------------------------------------------------------------

IDS = (11, 32, 13, 1, 2, 3)
GARBAGE = [
    b"",
    b"\x00" * 50,
    b"\xff" * 7,
    b"\xff\xff",
    b"\xff\xff\x0b",
    b"\xff\xff\x0b\x02",
    b"\xff\xff\x0b\xff\x00",
    codec.status(11, 0, b"\x01\x02\x03"),  # a well-formed reply of the wrong length
    codec.status(99, 0, b""),  # a reply from a servo nobody asked
    bytes(range(256)),
    b"\xff\xff\x0b\x05\x00\x01\x02\x03",  # truncated frame that swallows the real reply's first bytes
]


@pytest.fixture(scope="module")
def emu() -> Iterator[FeetechEmulator]:
    with FeetechEmulator(IDS) as e:
        yield e


@pytest.mark.parametrize("garbage", GARBAGE, ids=[g[:6].hex() or "none" for g in GARBAGE])
async def test_bus_with_garbage_before_the_reply(emu: FeetechEmulator, garbage: bytes) -> None:
    async with FeetechBus(emu.path, retries=0, margin_s=0.02) as bus:
        emu.garbage_before_next_reply = garbage
        before = bus.stats.as_dict()
        try:
            code = await bus.ping(11)
            assert code == 0
        except ServoError as exc:  # typed, and counted in the bus statistics
            after = bus.stats.as_dict()
            counted = sum(after[k] - before[k] for k in ("timeouts", "checksum_errors", "protocol_errors"))
            assert counted >= 1, (type(exc).__name__, after)
        emu.garbage_before_next_reply = b""
        assert await bus.ping(11) == 0  # and the bus still works


@pytest.mark.parametrize("corrupt", [1, 2, 3])
async def test_corrupted_replies_are_retried_then_typed(emu: FeetechEmulator, corrupt: int) -> None:
    async with FeetechBus(emu.path, retries=2, margin_s=0.02) as bus:
        emu.faults(13).corrupt_replies = corrupt
        if corrupt <= 2:
            assert await bus.ping(13) == 0
            assert bus.stats.retries == corrupt and bus.stats.checksum_errors == corrupt
        else:
            with pytest.raises(ServoChecksumError):
                await bus.ping(13)
            assert bus.stats.checksum_errors == 3
        emu.faults(13).corrupt_replies = 0
        assert await bus.ping(13) == 0


async def test_random_garbage_never_breaks_the_bus(emu: FeetechEmulator) -> None:
    import random

    rng = random.Random(1234)
    async with FeetechBus(emu.path, retries=1, margin_s=0.02) as bus:
        ok = errors = 0
        for _ in range(60):
            emu.garbage_before_next_reply = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
            try:
                replies = await bus.sync_read(56, 15, IDS)
                assert set(replies) == set(IDS)
                ok += 1
            except (ServoTimeout, ServoChecksumError, ServoProtocolError):
                errors += 1
        emu.garbage_before_next_reply = b""
        assert ok + errors == 60 and ok > 0
        s = bus.stats
        assert s.transactions >= 60
        assert await bus.ping(1) == 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(garbage=st.binary(max_size=60))
async def test_hypothesis_garbage_into_the_bus(emu: FeetechEmulator, garbage: bytes) -> None:
    async with FeetechBus(emu.path, retries=0, margin_s=0.01) as bus:
        emu.garbage_before_next_reply = garbage
        try:
            replies = await bus.sync_read(56, 15, (11, 32))
            assert set(replies) == {11, 32} and all(len(p.params) == 15 for p in replies.values())
        except ServoError:
            s = bus.stats
            assert s.timeouts + s.checksum_errors + s.protocol_errors >= 1
        emu.garbage_before_next_reply = b""
