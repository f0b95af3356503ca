"""runtime.fly and open_outputs on fakes: one task group, its helpers, outputs that never hurt a flight."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any, cast

import pytest

from uamflight.config import TelemetryConfig
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission
from uamflight.runtime import Outputs, fly, open_outputs
from uamflight.sdnotify import SdNotify
from uamflight.service import Lifecycle
from uamflight.telemetry.log import read_log


class FakeMission:
    """A mission that runs for `for_s` (or raises `error`), noting what ran beside it."""

    def __init__(self, for_s: float = 0.05, error: Exception | None = None) -> None:
        self.result = MissionResult(outcome="landed", reason="")
        self.for_s, self.error = for_s, error
        self.helpers_seen: set[str] = set()

    async def run(self) -> MissionResult:
        await asyncio.sleep(self.for_s)
        self.helpers_seen = {t.get_name() for t in asyncio.all_tasks() if not t.done()}
        if self.error is not None:
            raise self.error
        return self.result


class FakeTap:
    def __init__(self, fail: bool = False) -> None:
        self.samples = 0
        self.fail = fail
        self.running = False

    def sample(self) -> None:
        if self.fail:
            raise RuntimeError("broken tap")
        self.samples += 1

    async def run(self) -> None:
        self.running = True
        await asyncio.Event().wait()


class Notes(SdNotify):
    def __init__(self) -> None:
        super().__init__(environ={})
        self.sent: list[tuple[str, str]] = []

    def stopping(self, status: str = "") -> None:
        self.sent.append(("stopping", status))


def _mission(m: FakeMission) -> Mission:
    return cast(Mission, m)


async def test_helpers_run_as_named_tasks_beside_the_mission_and_are_cancelled_after() -> None:
    cancelled: list[str] = []

    async def helper(name: str) -> None:
        try:
            await asyncio.Event().wait()
        except asyncio.CancelledError:
            cancelled.append(name)
            raise

    m = FakeMission()
    res = await fly(_mission(m), {"flight.link": helper("flight.link"), "arms.bus": helper("arms.bus")})
    assert res is m.result
    assert {"flight.link", "arms.bus", "mission"} <= m.helpers_seen
    assert sorted(cancelled) == ["arms.bus", "flight.link"]


async def test_a_failing_helper_is_logged_and_the_mission_goes_on(caplog: pytest.LogCaptureFixture) -> None:
    async def broken() -> None:
        raise OSError("port gone")

    m = FakeMission()
    with caplog.at_level(logging.ERROR):
        res = await fly(_mission(m), {"arms.bus": broken()})
    assert res.outcome == "landed"
    assert "task arms.bus failed" in caplog.text


async def test_an_unguarded_helper_failure_ends_the_run() -> None:
    async def world() -> None:
        raise RuntimeError("physics blew up")

    with pytest.raises(ExceptionGroup) as eg:
        await fly(_mission(FakeMission(for_s=10.0)), {"sim.physics": world()}, guard_helpers=False)
    assert eg.group_contains(RuntimeError)


async def test_a_mission_error_propagates_after_the_helpers_are_cancelled() -> None:
    stopped: list[bool] = []

    async def helper() -> None:
        try:
            await asyncio.Event().wait()
        finally:
            stopped.append(True)

    with pytest.raises(ExceptionGroup) as eg:
        await fly(_mission(FakeMission(error=ValueError("bad"))), {"h": helper()})
    assert eg.group_contains(ValueError) and stopped == [True]


async def test_on_mission_end_runs_in_the_mission_task_before_the_helpers_stop() -> None:
    seen: list[tuple[str | None, bool]] = []
    helper_alive = asyncio.Event()

    async def helper() -> None:
        helper_alive.set()
        try:
            await asyncio.Event().wait()
        finally:
            helper_alive.clear()

    def at_end() -> None:
        task = asyncio.current_task()
        seen.append((None if task is None else task.get_name(), helper_alive.is_set()))

    await fly(_mission(FakeMission()), {"h": helper()}, on_mission_end=at_end)
    assert seen == [("mission", True)]


async def test_the_tap_runs_beside_the_mission_and_takes_a_final_sample() -> None:
    tap = FakeTap()
    m = FakeMission()
    await fly(_mission(m), {}, outputs=Outputs(tap=tap))  # type: ignore[arg-type]
    assert tap.running and "telemetry.tap" in m.helpers_seen
    assert tap.samples == 1


async def test_a_failing_final_sample_never_reaches_the_flight(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.ERROR):
        res = await fly(_mission(FakeMission()), {}, outputs=Outputs(tap=FakeTap(fail=True)))  # type: ignore[arg-type]
    assert res.outcome == "landed"
    assert "final sample failed" in caplog.text


@pytest.mark.parametrize("watchdog", [False, True])
async def test_with_a_lifecycle_the_end_is_notified_with_the_outcome(watchdog: bool) -> None:
    notes = Notes()
    m = FakeMission()
    m.result.outcome, m.result.reason = "aborted", "no_roof"
    life = Lifecycle(notes)
    life.watchdog = _no_watchdog  # type: ignore[method-assign]
    life.needs_watchdog = lambda: watchdog  # type: ignore[method-assign]  # WATCHDOG_USEC set or not
    await fly(_mission(m), {}, lifecycle=life)
    assert notes.sent == [("stopping", "mission aborted no_roof")]
    # The watchdog task only when systemd asked for pings: without, the tasks are those of a run
    # without a lifecycle (lockstep results depend on them).
    assert ("sd.watchdog" in m.helpers_seen) == watchdog


async def _no_watchdog(mission: Any) -> None:
    await asyncio.Event().wait()


# --- open_outputs -----------------------------------------------------------------------------------


def _real_mission(vehicle: Any, mission: Any) -> Mission:
    # MissionTelemetry reads the config, subscribes to the events, hooks the raw taps: no port is touched
    # until it samples.
    return Mission(cast(Any, None), cast(Any, None), cast(Any, None), vehicle, mission)


async def test_nothing_asked_nothing_opened(vehicle: Any, mission: Any) -> None:
    async with contextlib.AsyncExitStack() as stack:
        out = await open_outputs(_real_mission(vehicle, mission), stack, vehicle_id="t1")
    assert out == Outputs()


async def test_a_flight_log_is_opened_and_closed_with_the_stack(
    tmp_path: Path, vehicle: Any, mission: Any
) -> None:
    path = tmp_path / "logs" / "flight.mcap"
    async with contextlib.AsyncExitStack() as stack:
        out = await open_outputs(_real_mission(vehicle, mission), stack, vehicle_id="t1", log_path=path)
        assert out.log is not None and out.tap is not None and out.publisher is None
    contents = read_log(path)
    assert not contents.truncated and contents.profile == "uamflight"


async def test_outputs_that_cannot_open_are_logged_and_stay_off(
    tmp_path: Path, vehicle: Any, mission: Any, caplog: pytest.LogCaptureFixture
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    telemetry = TelemetryConfig(enabled=True, listen=("no-such-protocol/127.0.0.1:1",))
    with caplog.at_level(logging.WARNING):
        async with contextlib.AsyncExitStack() as stack:
            out = await open_outputs(
                _real_mission(vehicle, mission),
                stack,
                vehicle_id="t1",
                telemetry=telemetry,
                log_path=blocker / "flight.mcap",
            )
    assert out == Outputs()
    assert "telemetry is off" in caplog.text and "flight log is off" in caplog.text
