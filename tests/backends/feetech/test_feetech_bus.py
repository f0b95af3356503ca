"""The asyncio driver against the emulator over a real pseudo-terminal."""

from __future__ import annotations

import asyncio
import contextlib
import time
from pathlib import Path

import pytest

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.feetech.emulator import FeetechEmulator
from uamflight.errors import ServoBusError, ServoChecksumError, ServoFault, ServoTimeout

SEED_IDS = (11, 32, 13, 1, 2, 3)

# How late a wake-up may come on a loaded CI machine: it stalls a process for 20-370 ms (measured, see
# conftest.py). The wall-clock upper bounds below only catch a bus that waits grossly long; that the bus
# waits exactly its deadline is checked on the timer it arms (`armed_timers_s`), which no stall can move.
SCHEDULING_MARGIN_S = 0.5


@pytest.fixture
def armed_timers_s(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """Every `asyncio.timeout_at` armed while the test runs, as seconds from the moment it was armed."""
    armed: list[float] = []
    real = asyncio.timeout_at

    def spy(when: float | None) -> asyncio.Timeout:
        if when is not None:
            armed.append(when - asyncio.get_running_loop().time())
        return real(when)

    monkeypatch.setattr(asyncio, "timeout_at", spy)
    return armed


async def test_ping_and_model(bus: FeetechBus) -> None:
    assert await bus.ping(11) == 0
    assert await bus.read_register(11, regs.MODEL_NUMBER) == 777
    assert bus.stats.transactions == 2 and bus.stats.retries == 0


async def test_write_read_round_trip(bus: FeetechBus, emulator: FeetechEmulator) -> None:
    assert await bus.write_register(2, regs.GOAL_POSITION, -1234) == 0
    assert await bus.read_register(2, regs.GOAL_POSITION) == -1234
    assert emulator.goal(2)[0] == -1234


async def test_sync_write_then_sync_read_round_trip(bus: FeetechBus, emulator: FeetechEmulator) -> None:
    goals = {i: codec.encode_goal(1000 + i, 200 + i) for i in SEED_IDS}
    await bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
    replies = await bus.sync_read(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, SEED_IDS)
    assert list(replies) == list(SEED_IDS)
    for i in SEED_IDS:
        assert replies[i].params == goals[i]
        assert emulator.goal(i) == (1000 + i, 200 + i)


async def test_full_state_sync_read_reflects_external_drive(
    bus: FeetechBus, emulator: FeetechEmulator
) -> None:
    emulator.set_present(13, -300, speed_steps_s=-40, load_permille=-250)
    replies = await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, SEED_IDS)
    fb = codec.decode_feedback(replies[13].params)
    assert (fb.position_steps, fb.speed_steps_s, fb.load_permille) == (-300, -40, -250)
    assert fb.voltage_dv == 120


async def test_silent_servo_times_out_naming_it_within_the_deadline(
    emulator: FeetechEmulator, armed_timers_s: list[float]
) -> None:
    emulator.faults(32).silent = True
    async with FeetechBus(emulator.path, retries=0) as bus:
        deadline = bus.deadline_s(len(codec.ping(32)), codec.status_size(0), 1)
        assert deadline < 0.005  # bytes at 1 Mbaud plus the margin, not the SDKs' 35-70 ms
        elapsed = []
        for _ in range(3):  # the best of three: a shared machine may deschedule one attempt
            t0 = time.perf_counter()
            with pytest.raises(ServoTimeout) as info:
                await bus.ping(32)
            elapsed.append(time.perf_counter() - t0)
            assert info.value.servo_id == 32 and "servo 32" in str(info.value)
    # The reply timer: armed once per attempt, for at most the deadline (it runs from when the request
    # left the wire, and a stall before it is armed only shortens it; the wall-clock lower bound below
    # shows that the wait is not shorter than the deadline).
    assert len(armed_timers_s) == 3
    assert all(t <= deadline for t in armed_timers_s), (armed_timers_s, deadline)
    assert deadline * 0.9 <= min(elapsed) <= deadline + SCHEDULING_MARGIN_S
    assert bus.stats.timeouts == 3


async def test_silent_servo_with_retries_costs_retries_plus_one_deadlines(
    emulator: FeetechEmulator, armed_timers_s: list[float]
) -> None:
    emulator.faults(32).silent = True
    async with FeetechBus(emulator.path, retries=2) as bus:
        deadline = bus.deadline_s(len(codec.ping(32)), codec.status_size(0), 1)
        elapsed = []
        for _ in range(3):  # best of three, as above
            t0 = time.perf_counter()
            with pytest.raises(ServoTimeout):
                await bus.ping(32)
            elapsed.append(time.perf_counter() - t0)
    assert bus.stats.retries == 6 and bus.stats.timeouts == 9
    assert len(armed_timers_s) == 9 and all(t <= deadline for t in armed_timers_s), armed_timers_s
    assert 3 * deadline * 0.9 <= min(elapsed) <= 3 * deadline + SCHEDULING_MARGIN_S


async def test_silent_servo_in_a_sync_read_keeps_the_others(
    bus: FeetechBus, emulator: FeetechEmulator
) -> None:
    emulator.faults(32).silent = True
    with pytest.raises(ServoTimeout) as info:
        await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, SEED_IDS)
    assert info.value.servo_ids == (32,)
    assert sorted(info.value.received) == sorted(set(SEED_IDS) - {32})


async def test_corrupted_reply_is_retried_and_succeeds(bus: FeetechBus, emulator: FeetechEmulator) -> None:
    emulator.faults(1).corrupt_replies = 1
    assert await bus.read_register(1, regs.PRESENT_VOLTAGE) == 120
    assert bus.stats.retries == 1 and bus.stats.checksum_errors == 1


async def test_persistent_corruption_raises_checksum_error(emulator: FeetechEmulator) -> None:
    emulator.faults(1).corrupt_replies = 10
    async with FeetechBus(emulator.path, retries=1, margin_s=0.02) as bus:
        with pytest.raises(ServoChecksumError):
            await bus.ping(1)
    assert bus.stats.checksum_errors == 2


async def test_late_reply_times_out_and_is_drained_before_the_next_request(emulator: FeetechEmulator) -> None:
    emulator.faults(1).delay_s = 0.06
    async with FeetechBus(emulator.path, retries=0, margin_s=0.02) as bus:
        with pytest.raises(ServoTimeout):
            await bus.read_register(1, regs.PRESENT_POSITION)
        emulator.faults(1).delay_s = 0.0
        await asyncio.sleep(0.1)  # the late position reply (2048) arrives now, between transactions
        await bus.write_register(1, regs.GOAL_POSITION, 77)
        assert await bus.read_register(1, regs.GOAL_POSITION) == 77  # not the stale 2048
    assert bus.stats.stale_bytes_drained >= codec.status_size(2)


async def test_echo_is_skipped(emulator: FeetechEmulator) -> None:
    emulator.echo = True
    async with FeetechBus(emulator.path, retries=0, margin_s=0.02) as bus:
        assert await bus.read_register(11, regs.MODEL_NUMBER) == 777
        replies = await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, SEED_IDS)
        assert len(replies) == 6
        await bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, {1: codec.encode_goal(10, 10)})
        assert await bus.ping(1) == 0  # the sync write's echo was drained, not taken as the reply
    assert bus.stats.echoes_skipped >= 2


async def test_garbage_before_reply_is_skipped(bus: FeetechBus, emulator: FeetechEmulator) -> None:
    emulator.garbage_before_next_reply = b"\x00\xff\x13\xff\xff\xff\x07"
    assert await bus.read_register(3, regs.MODEL_NUMBER) == 2057
    assert bus.stats.retries == 0


async def test_error_bits_raise_servo_fault_on_unicast_and_are_returned_by_sync_read(
    bus: FeetechBus, emulator: FeetechEmulator
) -> None:
    emulator.faults(2).error_bits = 0x20
    with pytest.raises(ServoFault) as info:
        await bus.read_register(2, regs.PRESENT_POSITION)
    assert (info.value.servo_id, info.value.flags, info.value.names) == (2, 0x20, ("overload",))
    assert await bus.read_register(2, regs.PRESENT_POSITION, check=False) == 2048
    replies = await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, SEED_IDS)
    assert replies[2].code == 0x20 and replies[1].code == 0
    assert codec.decode_feedback(replies[2].params).status == 0x20


async def test_bad_port_is_a_typed_error() -> None:
    bus = FeetechBus("/dev/does-not-exist-uamflight")
    with pytest.raises(ServoBusError, match="cannot open servo port"):
        await bus.open()


async def test_transactions_are_serialized(bus: FeetechBus) -> None:
    results = await asyncio.gather(*(bus.read_register(i, regs.MODEL_NUMBER) for i in SEED_IDS * 5))
    assert results == [777, 2825, 2057, 777, 2825, 2057] * 5
    assert bus.stats.retries == 0


async def test_unplugged_adapter_is_a_bus_error_not_a_hang() -> None:
    emu = FeetechEmulator(SEED_IDS)
    emu.start()
    async with FeetechBus(emu.path, retries=0, margin_s=0.02) as bus:
        assert await bus.ping(1) == 0
        emu.stop()  # the pty's other side goes away, as an unplugged USB adapter does
        async with asyncio.timeout(1.0):
            with pytest.raises((ServoBusError, ServoTimeout)):
                await bus.ping(1)
            await asyncio.sleep(0.05)
            with pytest.raises(ServoBusError):
                await bus.ping(1)


async def test_a_replugged_adapter_is_reopened_on_its_stable_path(tmp_path: Path) -> None:
    """The port's path is a symlink, as udev's rule makes one for the adapter: unplugged, the bus fails;
    plugged back (a new pty behind the same link), `reopen` brings it back."""
    link = tmp_path / "uamflight-servos"
    first = FeetechEmulator(SEED_IDS)
    link.symlink_to(first.start())
    async with FeetechBus(str(link), retries=0, margin_s=0.02) as bus:
        assert await bus.ping(1) == 0
        first.stop()
        link.unlink()
        async with asyncio.timeout(1.0):
            while not bus.failed:  # the read side sees the device go (EIO, or a run of empty reads)
                with contextlib.suppress(ServoBusError, ServoTimeout):
                    await bus.ping(1)
                await asyncio.sleep(0.01)
        with pytest.raises(ServoBusError, match="cannot open servo port"):
            await bus.reopen()  # not back yet
        with FeetechEmulator(SEED_IDS) as second:
            link.symlink_to(second.path)
            await bus.reopen()
            assert not bus.failed and await bus.ping(1) == 0


async def test_the_same_servos_come_back_on_a_new_pty_after_stop_and_start(tmp_path: Path) -> None:
    """The wire world's unplugged adapter: `stop` closes the pty, `start` opens a new one, and the servos
    kept power: a register written before the unplug reads back after it."""
    link = tmp_path / "uamflight-servos"
    emu = FeetechEmulator(SEED_IDS)
    link.symlink_to(emu.start())
    try:
        async with FeetechBus(str(link), retries=0, margin_s=0.02) as bus:
            await bus.write(1, regs.GOAL_ADDRESS, bytes([0x34, 0x08]))
            emu.stop()
            link.unlink()
            link.symlink_to(emu.start())
            await bus.reopen()
            assert (await bus.read(1, regs.GOAL_ADDRESS, 2)).params == bytes([0x34, 0x08])
    finally:
        emu.stop()


async def test_the_emulator_times_its_own_thread(bus: FeetechBus, emulator: FeetechEmulator) -> None:
    """Its timing tells a silent bus of the servos' side (their thread held up) from the driver's."""
    await bus.ping(11)
    t = emulator.timing
    assert t.requests >= 1 and 0.0 < t.longest_turn_s < SCHEDULING_MARGIN_S
    assert t.wakes_over_100ms == 0 or t.longest_wake_s > 0.1
    # a reply delayed on purpose is not the thread's turn-around, nor a late wake-up
    # (0.45 s: inside the bus's 0.5 s margin, and longer than any stall a loaded CI machine has shown)
    emulator.faults(11).delay_s = 0.45
    await bus.ping(11)
    emulator.faults(11).delay_s = 0.0
    assert t.longest_turn_s < 0.45 and t.longest_wake_s < 0.45
    # the servos' lock held for 0.4 s: their thread cannot run, as when the world's main thread holds it
    before = t.wakes_over_100ms
    with emulator.lock:
        await asyncio.sleep(0.6)
    await bus.ping(11)
    assert t.wakes_over_100ms >= before + 1 and t.longest_wake_s >= 0.5
    assert t.longest_wake_end_s <= time.monotonic()


async def test_an_unthreaded_emulator_is_served_from_its_callers_loop() -> None:
    """`start(threaded=False)`: no thread; the owner's loop selects on `fileno()` and calls `pump()`
    (the wire-level world does, from its physics loop); a reply delayed on purpose waits in its queue."""
    import threading

    emu = FeetechEmulator(SEED_IDS)
    path = emu.start(threaded=False)
    loop = asyncio.get_running_loop()
    timer: asyncio.TimerHandle | None = None

    def pump() -> None:
        nonlocal timer
        if timer is not None:
            timer.cancel()
            timer = None
        due_s = emu.pump()
        if due_s is not None:
            timer = loop.call_later(due_s, pump)

    loop.add_reader(emu.fileno(), pump)
    try:
        assert not any(t.name == "feetech-emulator" for t in threading.enumerate())
        async with FeetechBus(path, retries=0, margin_s=0.5) as bus:
            assert await bus.ping(11) == 0
            goals = {i: codec.encode_goal(500 + i, 100) for i in SEED_IDS}
            await bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
            replies = await bus.sync_read(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, SEED_IDS)
            assert {i: r.params for i, r in replies.items()} == goals
            emu.faults(2).delay_s = 0.15
            t0 = time.monotonic()
            assert await bus.ping(2) == 0
            assert time.monotonic() - t0 >= 0.15
    finally:
        loop.remove_reader(emu.fileno())
        emu.stop()
    assert emu.timing.requests >= 4 and emu.fileno() == -1 and emu.pump() is None
