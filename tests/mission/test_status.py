"""What the mission shows outside (`Mission.status()`, `events()`, `observer_trace()`) on the fakes."""

from __future__ import annotations

import asyncio
import dataclasses
import math

import pytest

from tests.fakes import FakeWorld
from uamflight.clock import SimClock
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission.record import MissionRecord
from uamflight.mission.result import ContactRecord
from uamflight.mission.runner import Mission
from uamflight.mission.status import (
    ContactRegistered,
    ContactRejected,
    EventFeed,
    EventQueue,
    LandingPlanned,
    MissionEnded,
    MissionStatus,
    PhaseBegan,
    PlaneEstimated,
)
from uamflight.model.landing import LandingPlan
from uamflight.model.surface import Plane
from uamflight.reasons import Reason

OVER_ROOF = (2.0, 0.5, -1.5)
PLANE = Plane((0.0, 0.34, -0.94), (2.0, 0.0, -0.8), 20.0, 90.0, 0.001, 3)
PLAN = LandingPlan(
    (2.0, 0.0, -1.8), (2.0, 0.0, -1.0), 1.57, {"right": (0.2, 0.4, 0.2), "left": (0.2, -0.4, 0.2)},
    {"right": (0.0, 0.1, 0.2), "left": (0.0, 0.1, 0.2)}, 20.0, 90.0, 0.2,
)  # fmt: skip


def _contact(t_s: float, arm: str = "right") -> ContactRecord:
    return ContactRecord(arm, t_s, t_s - 0.01, (2.0, 0.3, -0.9), (0.2, 0.4, 0.3), (0.3, 0.0, 0.0), 11.0)  # type: ignore[arg-type]


def _world(vehicle: VehicleConfig) -> FakeWorld:
    return FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})


def _names(events: list[object]) -> list[str]:
    return [e.name for e in events if isinstance(e, PhaseBegan)]


def test_before_the_run(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    st = m.status()
    assert (st.phase, st.outcome, st.contacts, st.rejected) == ("idle", "", 0, 0)
    assert st.last_beat_s == -math.inf and not st.streaming and not st.detector_armed
    assert st.vehicle.landed and st.t_s == w.clock.now() and st.arms is None
    assert m.observer_trace().t_s == () and m.events().drain() == []


def test_a_whole_mission_in_status_and_events(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    """No roof under the fakes: every phase up to probing, the search, home; status sampled on the way."""
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    q = m.events()
    seen: list[MissionStatus] = []

    async def main() -> None:
        async def watch() -> None:
            while True:
                seen.append(m.status())
                await w.clock.sleep(0.5)

        async with asyncio.TaskGroup() as tg:
            watcher = tg.create_task(watch())
            await m.run()
            watcher.cancel()

    w.run_until_complete(main, max_s=900.0)
    events = q.drain()
    flown = ["preflight", "takeoff", "approach", "probe", "failsafe", "done"]
    assert _names(events) == flown == [p.name for p in m.result.phases]
    assert [e.t_s for e in events if isinstance(e, PhaseBegan)] == [p.start_s for p in m.result.phases]
    end = events[-1]
    assert isinstance(end, MissionEnded) and (end.outcome, end.reason) == ("aborted", Reason.NO_ROOF)
    assert q.dropped == 0
    # While it runs: no outcome yet, the phases in order, the heartbeat fresh and the stream out in the air.
    assert all(s.outcome == "" for s in seen)
    phases = [s.phase for s in seen]
    assert phases[0] in ("preflight", "takeoff") and sorted(set(phases), key=phases.index) == [
        p for p in ["preflight", "takeoff", *flown[2:]] if p in phases
    ]
    probing = [s for s in seen if s.phase == "probe"]
    assert len(probing) > 100 and all(s.streaming and s.t_s - s.last_beat_s <= 0.5 for s in probing)
    assert [s.t_s for s in seen] == sorted(s.t_s for s in seen)
    final = m.status()
    assert (final.phase, final.outcome, final.reason) == ("done", "aborted", Reason.NO_ROOF)
    assert final.setpoints_sent > probing[-1].setpoints_sent > 0


def test_the_record_publishes_what_it_adds() -> None:
    clock, feed = SimClock(), EventFeed()
    q = feed.subscribe()
    rec = MissionRecord(clock, feed)
    clock.advance_to(1.0)
    rec.begin("probe")
    c = _contact(1.5)
    rec.add_contact(c)
    rec.reject(1.6, "unconfirmed", (0.1, 0.0, 0.0))
    rec.set_plane(PLANE)
    rec.set_plan(PLAN)
    events = q.drain()
    assert [type(e) for e in events] == [
        PhaseBegan, ContactRegistered, ContactRejected, PlaneEstimated, LandingPlanned,
    ]  # fmt: skip
    got = events[1]
    assert isinstance(got, ContactRegistered) and got.contact == c and got.t_s == 1.0
    c.confirmed_by = "residual"  # the mission's record may change later; the event it sent does not
    assert got.contact.confirmed_by == ""
    assert rec.result.contacts == [c] and rec.result.plane is PLANE and rec.result.plan is PLAN
    assert [r.why for r in rec.result.rejected] == ["unconfirmed"]
    assert q.drain() == []


def test_a_full_queue_drops_its_oldest_and_counts() -> None:
    feed = EventFeed()
    small, big = feed.subscribe(maxlen=3), feed.subscribe()
    for k in range(5):
        feed.publish(PhaseBegan(float(k), "probe"))
    late = feed.subscribe()
    feed.publish(PhaseBegan(5.0, "plan"))
    assert [e.t_s for e in small.drain()] == [3.0, 4.0, 5.0] and small.dropped == 3
    assert [e.t_s for e in big.drain()] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] and big.dropped == 0
    assert [e.t_s for e in late.drain()] == [5.0]


def _scripted(
    vehicle: VehicleConfig, mission: MissionConfig, q_len: int | None
) -> tuple[Mission, EventQueue | None]:
    """In the air, 40 contacts and rejections, then no roof: home. `q_len`: a subscriber that never reads."""
    w = _world(vehicle)
    w.flight.gyro_hz = 100.0
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    q = None if q_len is None else m.events(maxlen=q_len)

    async def sequence() -> None:
        await w.arms.enable()
        w.flight.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()
        m.io.checks.offboard_started()

        async def probe() -> None:
            for _ in range(20):
                m.record.add_contact(_contact(m.io.clock.now()))
                m.record.reject(m.io.clock.now(), "unconfirmed", (0.1, 0.0, 0.0))
                await m.io.wait(0.1)
            trace.append(len(m.observer_trace().t_s))
            raise MissionAborted(Reason.NO_ROOF, "test")

        await m._phase("probe", probe())

    trace: list[int] = []
    m._sequence = sequence  # type: ignore[method-assign]
    w.run_until_complete(m.run, max_s=300.0)
    assert trace and 0 < trace[0] < len(m.observer_trace().t_s)  # a copy of the trace so far
    return m, q


def test_a_consumer_that_never_reads_changes_nothing(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    alone, _ = _scripted(vehicle, mission, None)
    watched, q = _scripted(vehicle, mission, 2)
    sent = 1 + 40 + 2 + 1  # probe, 20 contacts and 20 rejections, failsafe and done, the end
    assert q is not None and q.dropped == sent - 2
    assert dataclasses.asdict(watched.result) == dataclasses.asdict(alone.result)
    assert [type(e) for e in q.drain()] == [PhaseBegan, MissionEnded]


def test_a_ground_stop_is_the_outcome(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    q = m.events()
    m.record.begin("preflight")
    m.stopped_on_ground("SIGTERM on the ground: stopped before take-off", disarmed=True)
    res = m.result
    assert (res.outcome, res.reason, res.disarmed) == ("aborted", Reason.SHUTDOWN_SIGNAL, True)
    assert res.message == "SIGTERM on the ground: stopped before take-off"
    assert res.phases[0].end_s == pytest.approx(w.clock.now())
    assert m.status().outcome == "aborted"
    end = q.drain()[-1]
    assert isinstance(end, MissionEnded) and end.reason == Reason.SHUTDOWN_SIGNAL


def test_the_observer_trace_is_compact_and_keeps_its_newest_samples() -> None:
    """Issue #21's soak: lists of floats and tuples grew 0.6 MB a minute while hovering; the trace is
    flat arrays with a cap, dropping its oldest half when full."""
    from uamflight.mission.pipeline import Trace

    tr = Trace(max_entries=100)
    for k in range(250):
        tr.add(0.02 * k, (float(k), -float(k), 0.5), k % 2 == 0)
    assert 50 <= len(tr) <= 100
    assert tr.t_s[-1] == pytest.approx(0.02 * 249) and tr.tau_nm[-1] == (249.0, -249.0, 0.5)
    first = round(tr.t_s[0] / 0.02)
    assert tr.t_s == pytest.approx([0.02 * k for k in range(first, 250)])  # contiguous, oldest dropped
    assert tr.armed == [k % 2 == 0 for k in range(first, 250)]
    assert tr.tau_nm[0] == (float(first), -float(first), 0.5)
