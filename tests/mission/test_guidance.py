"""The heartbeat-gated setpoint stream (`mission/guidance.py`) on the fakes: it streams at its rate only
while the mission's heartbeat is fresh, stops when the heartbeat goes stale, and resumes with it."""

from __future__ import annotations

import asyncio
import itertools
import math

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission.guidance import HEARTBEAT_STALE_S, Guidance, GuidanceLimits

START = (0.0, 0.0, -1.5)


def _world(vehicle: VehicleConfig) -> FakeWorld:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    w.flight.put_in_air(START)
    w.flight.setpoints.clear()
    return w


def _streamed(w: FakeWorld, t0: float, t1: float) -> list[float]:
    return [t for t, _, _ in w.flight.setpoints if t0 < t <= t1]


def _fly(w: FakeWorld, g: Guidance, script: object) -> None:
    async def main() -> None:
        async with asyncio.TaskGroup() as tg:
            stream = tg.create_task(g.run(), name="guidance.stream")
            await script  # type: ignore[misc]
            stream.cancel()

    w.run_until_complete(main, max_s=60.0)


async def _beat_until(w: FakeWorld, g: Guidance, until_s: float, every_s: float = 0.1) -> None:
    while w.clock.now() < until_s - 1e-9:
        g.beat()
        await w.clock.sleep(every_s)


def test_streams_at_its_rate_while_the_heartbeat_is_fresh(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w = _world(vehicle)
    g = Guidance(w.flight, w.clock, mission.geofence, GuidanceLimits(rate_hz=20.0))

    async def script() -> None:
        g.hold_here()
        await _beat_until(w, g, 2.0)

    _fly(w, g, script())
    ts = _streamed(w, 0.0, 2.0)
    assert len(ts) == pytest.approx(40, abs=1)
    gaps = [b - a for a, b in itertools.pairwise(ts)]
    assert max(gaps) == pytest.approx(0.05, abs=1e-6) and min(gaps) == pytest.approx(0.05, abs=1e-6)


def test_nothing_is_streamed_before_a_setpoint_or_without_a_heartbeat(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w = _world(vehicle)
    g = Guidance(w.flight, w.clock, mission.geofence, GuidanceLimits())

    seen: dict[str, object] = {}

    async def script() -> None:
        await _beat_until(w, g, 1.0)  # alive, but no setpoint yet
        seen["before"] = (g.streaming, len(w.flight.setpoints))
        g.hold_here()  # sends once, and beats once
        seen["held_at"] = w.clock.now()
        await w.clock.sleep(2.0)  # then no heartbeat

    _fly(w, g, script())
    assert seen["before"] == (False, 0)
    held_at = seen["held_at"]
    assert isinstance(held_at, float)
    assert _streamed(w, held_at + HEARTBEAT_STALE_S + 1e-6, 3.0) == []


def test_stops_when_the_heartbeat_goes_stale_and_resumes_with_it(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w = _world(vehicle)
    g = Guidance(w.flight, w.clock, mission.geofence, GuidanceLimits(rate_hz=20.0))
    seen: dict[str, bool] = {}

    async def script() -> None:
        g.hold_here()
        await _beat_until(w, g, 1.0)
        last_beat = g.last_beat_s
        await w.clock.sleep(HEARTBEAT_STALE_S + 0.2)  # the mission stalls
        seen["stale_streaming"] = g.streaming
        await w.clock.sleep(1.3)
        assert w.clock.now() - last_beat > HEARTBEAT_STALE_S
        await _beat_until(w, g, 4.0)  # the mission is back
        seen["resumed_streaming"] = g.streaming

    _fly(w, g, script())
    last_beat = 0.9  # the last beat of _beat_until(1.0) every 0.1 s
    before = _streamed(w, 0.0, 1.0)
    assert len(before) == pytest.approx(20, abs=1)
    # Fresh up to HEARTBEAT_STALE_S after the last beat, then silent until the heartbeat returns at 3.0 s.
    assert max(_streamed(w, 1.0, 3.0)) <= last_beat + HEARTBEAT_STALE_S + 1e-6
    assert max(_streamed(w, 1.0, 3.0)) > last_beat + HEARTBEAT_STALE_S - 0.05 - 1e-6
    assert _streamed(w, last_beat + HEARTBEAT_STALE_S + 1e-6, 3.0) == []
    assert seen == {"stale_streaming": False, "resumed_streaming": True}
    resumed = _streamed(w, 3.0, 4.0)
    assert resumed and min(resumed) <= 3.0 + 0.05 + 1e-6 and len(resumed) == pytest.approx(20, abs=1)


def test_the_setpoint_slews_to_the_goal_at_the_speed_limit_inside_the_fence(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w = _world(vehicle)
    lim = GuidanceLimits(speed_m_s=0.5, rate_hz=20.0)
    g = Guidance(w.flight, w.clock, mission.geofence, lim)
    hi = mission.geofence.max_ned_m

    async def script() -> None:
        g.hold_here()
        g.set_goal((hi[0] + 5.0, START[1], START[2]), 0.0)  # beyond the fence
        await _beat_until(w, g, 10.0)

    _fly(w, g, script())
    xs = [p[0] for _, p, _ in w.flight.setpoints]
    steps = [b - a for a, b in itertools.pairwise(xs)]
    assert max(steps) == pytest.approx(lim.speed_m_s / lim.rate_hz, rel=1e-6)
    assert max(xs) == pytest.approx(hi[0]) and g.goal[0] == pytest.approx(hi[0])


def test_a_non_finite_goal_aborts(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = _world(vehicle)
    g = Guidance(w.flight, w.clock, mission.geofence, GuidanceLimits())
    with pytest.raises(MissionAborted) as info:
        g.set_goal((math.nan, 0.0, -1.0))
    assert info.value.reason == "bad_setpoint"
