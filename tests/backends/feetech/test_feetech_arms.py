"""FeetechArms: joint <-> servo mapping, the cycle, refusals before the wire, servo loss."""

from __future__ import annotations

import asyncio
import itertools
import math
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uamflight.backends.feetech import arms as fa
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.arms import FeetechArms
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.feetech.emulator import FeetechEmulator
from uamflight.clock import RealClock
from uamflight.config import FeetechArmsConfig, VehicleConfig
from uamflight.config.vehicle import ServoConfig
from uamflight.errors import JointLimitError, ServoLost
from uamflight.ports import ArmsSample

SERVOS = [
    ServoConfig(id=11, gear_ratio=4.0, direction=-1, offset_rad=1.75),
    ServoConfig(id=32, gear_ratio=1.0, direction=-1, offset_rad=0.0),
    ServoConfig(id=3, gear_ratio=2.0, direction=-1, offset_rad=1.82),
    ServoConfig(id=1, gear_ratio=4.0, direction=1, offset_rad=-1.75),
]


def test_mid_position_is_the_offset_and_direction_and_ratio_apply() -> None:
    s = SERVOS[0]
    assert fa.steps_to_joint_rad(2048, s) == pytest.approx(1.75)
    # one servo turn (+4096 steps) is a quarter joint turn, reversed
    assert fa.steps_to_joint_rad(2048 + 4096, s) == pytest.approx(1.75 - math.pi / 2)
    assert fa.joint_rad_to_steps(1.75 - math.pi / 2, s) == 2048 + 4096
    assert fa.steps_s_to_joint_rad_s(4096, s) == pytest.approx(-math.pi / 2)
    assert fa.joint_speed_to_steps_s(math.pi / 2, s) == 4096
    assert fa.joint_speed_to_steps_s(1e-9, s) == 1  # never 0: Goal_Speed 0 means full speed


@given(st.sampled_from(SERVOS), st.integers(-20000, 20000))
def test_steps_joint_steps_is_exact(servo: ServoConfig, steps: int) -> None:
    assert fa.joint_rad_to_steps(fa.steps_to_joint_rad(steps, servo), servo) == steps


@given(st.sampled_from(SERVOS), st.floats(-math.pi, math.pi))
def test_joint_steps_joint_within_half_a_step(servo: ServoConfig, q: float) -> None:
    back = fa.steps_to_joint_rad(fa.joint_rad_to_steps(q, servo), servo)
    assert abs(back - q) <= 0.5 * fa.RAD_PER_STEP / servo.gear_ratio + 1e-12


async def _settle(arms: FeetechArms) -> None:
    """A round trip: the emulator handles requests in order, so the sync writes before it are applied."""
    await arms.bus.ping(arms.servo_ids[0])


def _backend(emu: FeetechEmulator, **kw: object) -> FeetechArmsConfig:
    return FeetechArmsConfig(port=emu.path, **kw)  # type: ignore[arg-type]


def _arms(vehicle: VehicleConfig, emu: FeetechEmulator, **kw: object) -> FeetechArms:
    backend = _backend(emu, **kw)
    # margin for a loaded test machine; deadlines themselves are tested in test_feetech_bus.py
    bus = FeetechBus(backend.port, backend.baud, backend.retries, margin_s=0.02)
    return FeetechArms(vehicle, backend, RealClock(), bus=bus)


@pytest.fixture
async def arms(vehicle: VehicleConfig, emulator: FeetechEmulator) -> AsyncIterator[FeetechArms]:
    async with _arms(vehicle, emulator) as a:
        yield a


async def test_open_reads_models_and_the_present_pose(arms: FeetechArms, vehicle: VehicleConfig) -> None:
    assert arms.models == {11: 777, 1: 777, 32: 2825, 2: 2825, 13: 2057, 3: 2057}
    right = arms.state("right")
    assert right.q_rad == pytest.approx(tuple(s.offset_rad for s in vehicle.arms["right"].servos))
    assert right.fault_flags == (0, 0, 0)
    assert right.temperature_c == (30.0, 30.0, 30.0)


async def test_command_is_written_by_the_next_cycle(
    arms: FeetechArms, emulator: FeetechEmulator, vehicle: VehicleConfig
) -> None:
    await arms.enable()
    assert all(emulator.servo(i).mem[40] == 1 and emulator.servo(i).mem[55] == 1 for i in arms.servo_ids)
    q = (1.2, 0.1, 1.0)
    arms.command("right", q, speed_rad_s=5.0)  # clipped to max_joint_speed_rad_s
    await arms.cycle()
    await _settle(arms)
    servos = vehicle.arms["right"].servos
    vmax = vehicle.arms["right"].max_joint_speed_rad_s
    for qi, s in zip(q, servos, strict=True):
        assert emulator.goal(s.id) == (fa.joint_rad_to_steps(qi, s), fa.joint_speed_to_steps_s(vmax, s))


async def test_standalone_emulator_moves_toward_the_goal(
    arms: FeetechArms, emulator: FeetechEmulator
) -> None:
    await arms.enable()
    start = arms.state("left").q_rad[1]
    arms.command("left", (-1.75, 0.3, 1.82), speed_rad_s=0.5)
    await arms.cycle()
    await asyncio.sleep(0.1)
    q2 = (await arms.cycle()).left.q_rad[1]
    assert start < q2 < 0.3
    assert (await arms.cycle()).left.qdot_rad_s[1] == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize(
    ("side", "q", "why"),
    [
        ("right", (1.2, 0.7, 0.0), "joint limits"),  # q2 > 0.6
        ("left", (-1.2, 0.0, -2.0), "joint limits"),  # q3 < -1.85
        ("right", (math.nan, 0.0, 0.0), "joint limits"),
        ("right", (-1.0, 0.0, 0.0), "pivot"),  # 0.75 rad from the left pivot at -1.75
        ("left", (1.0, 0.0, 0.0), "pivot"),  # 0.75 rad from the right pivot at 1.75
        ("left", (3.0, 0.0, 0.0), "pivot"),  # 1.25 rad from the right pivot at 1.75
    ],
)
async def test_refusals_write_nothing(
    arms: FeetechArms, emulator: FeetechEmulator, side: str, q: tuple[float, float, float], why: str
) -> None:
    await arms.enable()
    await arms.cycle()
    await _settle(arms)
    goals_before = {i: emulator.goal(i) for i in arms.servo_ids}
    tx_before = arms.bus.stats.bytes_tx
    n_requests = len(emulator.requests)
    with pytest.raises(JointLimitError, match=why):
        arms.command(side, q, 0.3)  # type: ignore[arg-type]
    assert arms.bus.stats.bytes_tx == tx_before and len(emulator.requests) == n_requests
    await arms.cycle()
    await _settle(arms)
    assert {i: emulator.goal(i) for i in arms.servo_ids} == goals_before


async def test_pivot_rule_uses_the_other_arms_goal(arms: FeetechArms) -> None:
    await arms.enable()
    arms.command("right", (2.9, 0.0, 0.0), 0.5)  # 1.53 from the left pivot at -1.75 (wrapped), allowed
    with pytest.raises(JointLimitError, match="pivot"):
        arms.command("left", (-2.4, 0.0, 0.0), 0.5)  # 0.98 from the right goal (wrapped)
    arms.command("left", (-1.5, 0.0, 0.0), 0.5)


async def test_run_streams_samples_on_the_clock(vehicle: VehicleConfig, emulator: FeetechEmulator) -> None:
    async with _arms(vehicle, emulator, cycle_hz=200.0) as arms:
        task = asyncio.create_task(arms.run())
        got: list[ArmsSample] = []
        async with asyncio.timeout(2.0):
            async for s in arms.samples():
                got.append(s)
                if len(got) == 11:  # the open() cycle + 10
                    break
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
    times = [s.t_s for s in got[1:]]
    assert all(b > a for a, b in itertools.pairwise(times))
    period_s = (times[-1] - times[0]) / 9
    assert 0.9 / 200.0 <= period_s < 0.05  # paced by the clock, never faster than cycle_hz


@pytest.mark.parametrize("action", ["hold", "torque_off"])
async def test_lost_servo_is_reported_by_id_and_the_safe_state_applies(
    vehicle: VehicleConfig, emulator: FeetechEmulator, action: str
) -> None:
    async with _arms(vehicle, emulator, on_servo_lost=action) as arms:
        await arms.enable()
        q_before = arms.state("right").q_rad
        emulator.faults(32).silent = True
        sample = await arms.cycle()
        assert arms.lost_servo_ids == {32}
        assert sample.right.fault_flags[1] & fa.FAULT_LOST
        assert sample.right.fault_flags[0] == 0 and sample.left.fault_flags == (0, 0, 0)
        assert sample.right.q_rad[1] == q_before[1]  # last known value, flagged
        with pytest.raises(ServoLost, match="32"):
            arms.command("left", (-1.5, 0.0, 1.82), 0.5)
        torque = {i: emulator.servo(i).mem[40] for i in arms.servo_ids if i != 32}
        assert set(torque.values()) == ({1} if action == "hold" else {0})
        assert arms.torque_enabled == (action == "hold")


def _behind_a_symlink(
    vehicle: VehicleConfig, tmp_path: Path
) -> tuple[Path, FeetechEmulator, FeetechArmsConfig, FeetechBus, tuple[int, ...], dict[int, int]]:
    """An adapter behind a udev-like symlink: (link, its emulator, backend config, bus, ids, models)."""
    servos = [s for side in ("right", "left") for s in vehicle.arms[side].servos]
    ids, models = tuple(s.id for s in servos), {s.id: regs.MODEL_NUMBERS[s.model] for s in servos}
    link = tmp_path / "uamflight-servos"
    emu = FeetechEmulator(ids, models)
    link.symlink_to(emu.start())
    backend = FeetechArmsConfig(port=str(link), on_servo_lost="hold")
    bus = FeetechBus(str(link), backend.baud, backend.retries, margin_s=0.02)
    return link, emu, backend, bus, ids, models


async def test_an_adapter_unplugged_between_cycles_is_lost_servos_not_a_dead_stream(
    vehicle: VehicleConfig, tmp_path: Path
) -> None:
    """Found by the companion fault campaign (wire path): the bus's reader saw the device go between two
    cycles, the cycle's first reopen failed (not back yet), and the next read's "not open" passed for a
    deliberate close: the arms stream ended and the mission with it, the vehicle left in the air."""
    link, emu, backend, bus, _, _ = _behind_a_symlink(vehicle, tmp_path)
    async with FeetechArms(vehicle, backend, RealClock(), bus=bus) as arms:
        await arms.enable()
        emu.stop()
        link.unlink()
        async with asyncio.timeout(2.0):
            while not bus.failed:  # noqa: ASYNC110 -- no cycle: the bus's reader alone sees the device go
                await asyncio.sleep(0.005)
        for _ in range(3):
            sample = await arms.cycle()  # raised ServoBusError("... is not open") before the fix
        assert arms.port_down_since_s is not None and arms.port_failures == 1
        assert arms.lost_servo_ids == set(arms.servo_ids)
        assert all(f & fa.FAULT_LOST for f in sample.right.fault_flags + sample.left.fault_flags)


async def test_an_unplugged_adapter_loses_every_servo_and_the_port_comes_back(
    vehicle: VehicleConfig, tmp_path: Path
) -> None:
    """Issue #21: the servo adapter unplugged for a while and plugged back (a new device behind the
    udev symlink). The cycle never raises: every servo is lost (the `hold` policy), the samples go on
    with the last known angles flagged; the port is retried and, when it is back, the servos report
    fresh values again, still flagged lost until the operator clears them."""
    link, first, backend, bus, ids, models = _behind_a_symlink(vehicle, tmp_path)
    async with FeetechArms(vehicle, backend, RealClock(), bus=bus) as arms:
        await arms.enable()
        q_before = arms.state("right").q_rad
        first.stop()
        link.unlink()
        async with asyncio.timeout(2.0):
            while arms.port_down_since_s is None:
                sample = await arms.cycle()
        sample = await arms.cycle()
        assert arms.lost_servo_ids == set(arms.servo_ids) and arms.port_failures == 1
        assert all(f & fa.FAULT_LOST for f in sample.right.fault_flags + sample.left.fault_flags)
        assert sample.right.q_rad == q_before  # the last known angles, flagged
        with FeetechEmulator(ids, models) as second:
            second.set_present(11, 1000)  # moved while unplugged
            link.symlink_to(second.path)
            async with asyncio.timeout(3.0):  # retried every PORT_RETRY_S
                while arms.port_down_since_s is not None:
                    sample = await arms.cycle()
                    await asyncio.sleep(0.01)
            sample = await arms.cycle()
            assert sample.right.q_rad[0] != q_before[0]  # a fresh reading, not the held one
            assert all(f & fa.FAULT_LOST for f in sample.right.fault_flags)  # latched
            arms.clear_lost()
            sample = await arms.cycle()
            assert sample.right.fault_flags == (0, 0, 0) and sample.left.fault_flags == (0, 0, 0)


async def test_present_current_comes_in_the_joints_sign(
    arms: FeetechArms, emulator: FeetechEmulator, vehicle: VehicleConfig
) -> None:
    """A servo mounted the other way round (direction -1) reports the joint's torque with the other sign:
    JointState.current_a is the joint's (the load channel sums joint torques)."""
    for side in ("right", "left"):
        for s in vehicle.arms[side].servos:
            emulator.set_present(s.id, 2048, 0.0, 0, current_counts=100)  # +0.65 A in the servo's own sense
    sample = await arms.cycle()
    for side in ("right", "left"):
        want = tuple(s.direction * 100 * 0.0065 for s in vehicle.arms[side].servos)
        assert sample.side(side).current_a == pytest.approx(want)
    assert {s.direction for s in vehicle.arms["left"].servos} == {-1, 1}  # both senses are in the test
