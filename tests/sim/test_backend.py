"""SimBackend: the ports over the world, lockstep on sim time; determinism."""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest
from sim_helpers import no_roof

from uamflight.clock import SimEnded
from uamflight.errors import FlightError, JointLimitError
from uamflight_sim.inprocess.backend import SimBackend, run_until
from uamflight_sim.scenario import Scenario

pytestmark = pytest.mark.sitl


@pytest.fixture
def backend(vehicle):  # type: ignore[no-untyped-def]
    b = SimBackend(vehicle, no_roof(max_sim_time_s=60.0))
    yield b
    b.close()


async def test_streams_deliver_every_sample_in_order_on_sim_time(backend: SimBackend) -> None:
    f = backend.flight
    got: list[float] = []
    motors: list[float] = []
    arms: list[float] = []

    async def gyro() -> None:
        async for s in f.gyro():
            got.append(s.t_s)

    async def mot() -> None:
        async for s in f.motors():
            motors.append(s.t_s)

    async def arm() -> None:
        async for s in backend.arms.samples():
            arms.append(s.t_s)

    async def main() -> tuple[float, float]:
        async with asyncio.TaskGroup() as tg:
            tasks = [tg.create_task(c()) for c in (gyro, mot, arm)]
            start = backend.clock.now()  # the first physics batch has run: a few ms
            await backend.clock.sleep(2.0)
            now = backend.clock.now()
            backend.stop()
        del tasks
        return start, now

    start, now = await run_until(backend, main())
    assert start < 0.01 and now - start == pytest.approx(2.0, abs=1e-9)
    dt = np.diff(got)
    assert len(got) >= 499 and np.allclose(dt, 1 / 250, atol=1e-9)
    assert np.allclose(np.diff(motors), 1 / 250, atol=1e-9) and np.allclose(np.diff(arms), 1 / 100, atol=1e-9)
    assert backend.dropped_samples == 0


async def test_flight_commands_follow_px4_rules(backend: SimBackend) -> None:
    f, clk = backend.flight, backend.clock

    async def main() -> None:
        await f.connect()
        with pytest.raises(FlightError):
            await f.takeoff(1.0)  # not armed
        await f.arm()
        with pytest.raises(FlightError):
            await f.start_offboard()  # no setpoint yet
        await f.takeoff(1.2)
        await clk.sleep(6.0)
        st = f.state()
        assert st.mode == "hold" and st.armed and not st.landed
        assert st.t_s <= clk.now() and clk.now() - st.t_s < 0.03
        with pytest.raises(FlightError):
            await f.disarm()  # in the air
        with pytest.raises(FlightError):
            await f.arm()  # in the air
        f.set_position_ned((0.5, 0.0, st.pos_ned_m[2]), 0.0)
        await f.start_offboard()
        assert f.state().mode == "offboard"
        await clk.sleep(0.6)  # no refresh: offboard loss
        assert f.state().mode == "failsafe"
        await clk.sleep(2.0)  # failsafe hold, then land
        assert f.state().mode == "land"
        for _ in range(200):
            await clk.sleep(0.1)
            if not f.state().armed:
                break
        st = f.state()
        assert not st.armed and st.landed and st.mode == "disarmed"
        backend.stop()

    await run_until(backend, main())


async def test_arms_refuse_bad_commands_without_moving(backend: SimBackend) -> None:
    a = backend.arms
    before = list(backend.core.servos.target)
    with pytest.raises(JointLimitError):
        a.command("right", (0.0, 0.9, 0.0), 0.3)  # q2 limit 0.6
    with pytest.raises(JointLimitError):
        a.command("right", (-1.0, 0.0, 0.0), 0.3)  # within 1.3 rad of the left pivot (-1.19)
    with pytest.raises(JointLimitError):
        a.command("left", (math.nan, 0.0, 0.0), 0.3)
    assert backend.core.servos.target == before
    a.command("right", (1.5, 0.0, 1.0), 0.5)

    async def main() -> None:
        await backend.clock.sleep(5.0)
        st = a.state("right")
        assert st.q_rad == pytest.approx((1.5, 0.0, 1.0), abs=math.radians(0.5))
        assert st.t_s == pytest.approx(backend.clock.now(), abs=0.011)
        backend.stop()

    await run_until(backend, main())


async def test_sleepers_end_with_the_run(vehicle) -> None:  # type: ignore[no-untyped-def]
    b = SimBackend(vehicle, no_roof(max_sim_time_s=0.5))
    try:

        async def main() -> None:
            with pytest.raises(SimEnded):
                await b.clock.sleep(10.0)
            async for _ in b.flight.gyro():
                pass  # ends: the run closed the stream

        await run_until(b, main())
        assert b.clock.now() == pytest.approx(0.5)
        truth = b.truth()
        assert {c.link for c in truth.contacts} >= {"foot_0", "foot_1"}
        assert not truth.roof.present
    finally:
        b.close()


async def test_a_paced_run_never_runs_ahead_of_its_speed(vehicle) -> None:  # type: ignore[no-untyped-def]
    """`speed` bounds sim seconds per wall second from above (a slow machine may run slower, never faster)."""
    b = SimBackend(vehicle, no_roof(max_sim_time_s=0.4), speed=4.0)
    try:
        stamps: list[tuple[float, float]] = []

        async def main() -> None:
            try:
                while True:
                    await b.clock.sleep(0.05)
                    stamps.append((b.clock.now(), time.perf_counter()))
            except SimEnded:
                pass

        await run_until(b, main())
    finally:
        b.close()
    assert len(stamps) >= 6
    (s0, w0), (s1, w1) = stamps[0], stamps[-1]
    assert w1 - w0 >= (s1 - s0) / 4.0 - 0.003  # PACE_SLACK_S, the one allowed lead
    with pytest.raises(ValueError, match="positive factor"):
        SimBackend(vehicle, no_roof(), speed=0.0)


def _trajectory(vehicle, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    b = SimBackend(vehicle, Scenario.from_slope(20.6, max_sim_time_s=4.0), seed=seed)
    gyro: list[tuple[float, ...]] = []
    pos: list[tuple[float, ...]] = []

    async def main() -> None:
        async def eat() -> None:
            async for s in b.flight.gyro():
                gyro.append((s.t_s, s.wx_rad_s, s.wy_rad_s, s.wz_rad_s))

        async with asyncio.TaskGroup() as tg:
            tg.create_task(eat())
            await b.flight.arm()
            await b.flight.takeoff(1.0)
            b.arms.command("right", (1.0, 0.2, 1.0), 0.5)
            try:
                while True:
                    await b.clock.sleep(0.05)
                    pos.append(b.truth().pos_ned_m)
            except SimEnded:
                pass

    asyncio.run(run_until(b, main()))
    b.close()
    return np.array(gyro), np.array(pos)


def test_same_seed_same_run_bit_for_bit(vehicle) -> None:  # type: ignore[no-untyped-def]
    g1, p1 = _trajectory(vehicle, 7)
    g2, p2 = _trajectory(vehicle, 7)
    g3, _ = _trajectory(vehicle, 8)
    assert g1.shape == g2.shape and np.array_equal(g1, g2) and np.array_equal(p1, p2)
    assert not np.array_equal(g1, g3)
