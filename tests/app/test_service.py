"""`service.Lifecycle` and `stop_on_ground` on fakes: sd_notify per phase, what a stop signal does where."""

from __future__ import annotations

import asyncio
import signal
from dataclasses import dataclass, field
from typing import Any, cast

from uamflight.clock import RealClock
from uamflight.errors import FlightError
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission, MissionPorts
from uamflight.ports import VehicleState
from uamflight.sdnotify import SdNotify
from uamflight.service import Lifecycle, stop_on_ground


class Notes(SdNotify):
    def __init__(self) -> None:
        super().__init__(environ={})
        self.sent: list[tuple[str, str]] = []

    def ready(self, status: str = "") -> None:
        self.sent.append(("ready", status))

    def status(self, status: str) -> None:
        self.sent.append(("status", status))

    def stopping(self, status: str = "") -> None:
        self.sent.append(("stopping", status))


def _state(armed: bool) -> VehicleState:
    return VehicleState(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), armed, True, "hold")


@dataclass
class FakeFlight:
    armed: bool = True
    refuse_disarm: bool = False
    calls: list[str] = field(default_factory=list)

    def state(self) -> VehicleState:
        return _state(self.armed)

    async def disarm(self) -> None:
        self.calls.append("disarm")
        if self.refuse_disarm:
            raise FlightError("disarm refused")
        self.armed = False


@dataclass
class FakeArms:
    fail: bool = False
    calls: list[str] = field(default_factory=list)

    async def disable(self) -> None:
        self.calls.append("torque off")
        if self.fail:
            raise FlightError("bus gone")


class FakeMission:
    """Hangs in preflight until cancelled; records aborts and ground stops."""

    def __init__(self, flight: FakeFlight, arms: FakeArms) -> None:
        self.result = MissionResult()
        self.ports = MissionPorts(cast(Any, flight), cast(Any, arms), RealClock())
        self.aborts: list[tuple[str, str]] = []
        self.stops: list[tuple[str, bool]] = []
        self.started = asyncio.Event()

    async def run(self) -> MissionResult:
        self.result.begin("preflight", self.ports.clock.now())
        self.started.set()
        await asyncio.Event().wait()
        return self.result

    def abort(self, reason: str, message: str) -> None:
        self.aborts.append((reason, message))

    def stopped_on_ground(self, message: str, disarmed: bool) -> None:
        self.stops.append((message, disarmed))


def test_ready_once_preflight_passed_status_for_every_other_phase() -> None:
    notes = Notes()
    seen: list[str] = []
    hook = Lifecycle(notes).phase_hook(lambda name, t: seen.append(name))
    for name in ("preflight", "takeoff", "approach"):
        hook(name, 1.0)
    assert notes.sent == [
        ("status", "preflight at t 1.0 s"),
        ("ready", "takeoff at t 1.0 s"),
        ("status", "approach at t 1.0 s"),
    ]
    assert seen == ["preflight", "takeoff", "approach"]


async def test_a_stop_on_the_ground_stops_the_mission_torque_off_and_disarm() -> None:
    notes = Notes()
    life = Lifecycle(notes)
    flight, arms = FakeFlight(armed=True), FakeArms()
    m = FakeMission(flight, arms)
    released: list[bool] = []
    life.on_stop.append(lambda: released.append(True))
    life.phase_hook()("preflight", 0.0)
    task = asyncio.create_task(life.run_mission(cast(Mission, m)))
    await m.started.wait()
    life._on_signal(signal.SIGTERM)
    async with asyncio.timeout(5.0):
        await task
    # Recorded by the mission (tests/mission/test_status.py checks what Mission.stopped_on_ground records).
    assert m.stops == [("SIGTERM on the ground: stopped before take-off", True)]
    assert arms.calls == ["torque off"] and flight.calls == ["disarm"]
    assert released == [True] and ("stopping", "SIGTERM: stopping on the ground") in notes.sent


async def test_a_stop_in_the_air_aborts_the_mission_and_a_second_one_is_ignored() -> None:
    notes = Notes()
    life = Lifecycle(notes)
    m = FakeMission(FakeFlight(), FakeArms())
    life._mission = cast(Mission, m)
    life.phase_hook()("probe", 30.0)
    life._on_signal(signal.SIGINT)
    life._on_signal(signal.SIGTERM)
    assert m.aborts == [("shutdown_signal", "SIGINT in flight: flew home and landed")]
    assert [s for k, s in notes.sent if k == "stopping"] == ["SIGINT: flying home to land, then exit"]


async def test_a_stop_while_landing_lets_the_landing_finish() -> None:
    life = Lifecycle(Notes())
    m = FakeMission(FakeFlight(), FakeArms())
    life._mission = cast(Mission, m)
    life.phase_hook()("land", 90.0)
    life._on_signal(signal.SIGTERM)
    assert m.aborts == [] and not life.stopped_on_ground


async def test_ground_stop_steps_are_best_effort_each() -> None:
    flight, arms = FakeFlight(armed=True), FakeArms(fail=True)
    # torque off failed: the disarm still ran
    assert await stop_on_ground(cast(Any, flight), cast(Any, arms), RealClock())
    assert flight.calls == ["disarm"]
    flight, arms = FakeFlight(armed=True, refuse_disarm=True), FakeArms()
    assert not await stop_on_ground(cast(Any, flight), cast(Any, arms), RealClock())
    assert arms.calls == ["torque off"] and flight.calls == ["disarm"]
