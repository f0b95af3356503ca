"""`telemetry_feed.MissionTelemetry` on the fakes: phases, contacts, rejections, plane, plan from events."""

from __future__ import annotations

import dataclasses
from typing import Any, cast

from tests.fakes import FakeWorld
from tests.mission.test_status import OVER_ROOF, PLAN, PLANE, _contact
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission.runner import Mission
from uamflight.reasons import Reason
from uamflight.runtime import Outputs, fly
from uamflight.telemetry.messages import (
    ContactMsg,
    LandingMsg,
    LogMsg,
    Msg,
    StateMsg,
    StreamsSample,
    SurfaceMsg,
    stream_messages,
)
from uamflight.telemetry_feed import MissionTelemetry


class Stats:
    dropped = 0
    lost = 0


class RecordingLog:
    """The FlightLog's write side: every message kept (a streams sample as the messages its writer
    process makes of it)."""

    def __init__(self) -> None:
        self.stats = Stats()
        self.written: list[tuple[str, Msg]] = []

    def write(self, topic: str, msg: Msg | StreamsSample) -> None:
        if isinstance(msg, StreamsSample):
            self.written.extend(stream_messages(msg))
        else:
            self.written.append((topic, msg))

    def write_gyro_pose(self, gyro: object, pose: object) -> None:
        self.written += [("raw/gyro", cast(Msg, gyro)), ("raw/pose", cast(Msg, pose))]

    def topic(self, name: str) -> list[Any]:
        return [m for t, m in self.written if t == name]


def test_the_tap_turns_events_into_messages(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    log = RecordingLog()
    tap = MissionTelemetry(m, None, cast(Any, log))
    c = _contact(0.0)

    async def sequence() -> None:
        await w.arms.enable()
        w.flight.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()

        async def probe() -> None:
            await m.io.wait(0.5)
            m.record.add_contact(c)
            m.record.reject(0.55, "unconfirmed", (0.2, 0.0, 0.0))
            await m.io.wait(0.5)

        await m._phase("probe", probe())
        m._begin("plan")  # shorter than one sample: its log line still goes out
        m.record.set_plane(dataclasses.replace(PLANE, incline_ci95_deg=1.5, heading_ci95_deg=4.0))
        m.record.set_plan(PLAN)
        m._begin("align")
        await m.io.wait(0.5)
        raise MissionAborted(Reason.NO_ROOF, "test")

    m._sequence = sequence  # type: ignore[method-assign]
    res = w.run_until_complete(lambda: fly(m, {}, outputs=Outputs(log=cast(Any, log), tap=tap)), max_s=300.0)
    assert res.reason == Reason.NO_ROOF and tap.errors == 0
    phases = [msg.text for msg in log.topic("log") if msg.text.startswith("phase ")]
    assert phases == ["phase probe", "phase plan", "phase align", "phase failsafe", "phase done"]
    contacts: list[ContactMsg] = log.topic("contact")
    assert [(k.arm, k.t_s, k.point_world_m) for k in contacts] == [
        ("right", c.t_s, c.point_world_m),
        (None, 0.55, None),
    ]
    assert "contact rejected: unconfirmed" in [msg.text for msg in log.topic("log")]
    (surface,) = cast(list[SurfaceMsg], log.topic("surface"))
    (landing,) = cast(list[LandingMsg], log.topic("landing"))
    assert surface.incline_deg == PLANE.incline_deg and landing.touchdown_ned_m == PLAN.touchdown_ned_m
    assert (surface.incline_ci95_deg, surface.heading_ci95_deg) == (1.5, 4.0)  # the interval goes out too
    states: list[StateMsg] = log.topic("state")
    assert states[-1].phase == "done" and {s.phase for s in states} >= {"probe", "align", "failsafe"}
    assert all(isinstance(msg, LogMsg) for msg in log.topic("log"))
