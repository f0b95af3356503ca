"""`fly()`: one TaskGroup around one Mission, the backends' helper tasks, telemetry and the flight log.

Every composition root (`uamflight run`, `uamflight sim`, `uamflight sim --wire`) chooses its backends and
its outputs, then calls `fly`. What runs beside the mission is named tasks in the one TaskGroup; when the
mission ends they are cancelled, after one final telemetry sample (the last phase and the outcome).
Telemetry and the flight log are optional and can never affect the flight: a failure to open one is
logged and it stays off, a failure while running is logged and counted.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable, Coroutine, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uamflight.clock import SimEnded
from uamflight.config import TelemetryConfig
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission
from uamflight.ports import Clock, Flight
from uamflight.service import Lifecycle

if TYPE_CHECKING:
    from uamflight.telemetry.foxglove_live import FoxgloveLive
    from uamflight.telemetry.log import FlightLog
    from uamflight.telemetry.scene import TrueRoof
    from uamflight.telemetry.zenoh import TelemetryPublisher
    from uamflight.telemetry_feed import MissionTelemetry

logger = logging.getLogger(__name__)

Helpers = Mapping[str, Coroutine[Any, Any, object]]  # task name -> the coroutine it runs
#: Wraps the mission's Flight and Clock before the Mission is built (a debug hook: `uamflight.debug`).
PortsHook = Callable[[Flight, Clock, Lifecycle], tuple[Flight, Clock]]
LOG_DRAIN_S = 5.0  # the flight log's final drain on the drone (FlightLog.stop's default)


@dataclass
class Outputs:
    """What a run feeds beside the flight: the Zenoh publisher, the flight log, the tap feeding both."""

    publisher: TelemetryPublisher | None = None
    log: FlightLog | None = None
    tap: MissionTelemetry | None = None

    def final_sample(self) -> None:
        """The last phase and the outcome go out too; never raises."""
        if self.tap is None:
            return
        try:
            self.tap.sample()
        except Exception:
            logger.exception("telemetry: the final sample failed")


async def open_outputs(
    mission: Mission,
    stack: contextlib.AsyncExitStack,
    *,
    vehicle_id: str,
    telemetry: TelemetryConfig | None = None,
    log_path: Path | None = None,
    log_queue_depth: int | None = None,
    log_drain_s: float = LOG_DRAIN_S,
    log_metadata: Mapping[str, str] | None = None,
    log_rotate_mb: float | None = None,
    true_roof: TrueRoof | None = None,
    live: FoxgloveLive | None = None,
) -> Outputs:
    """Open the publisher (when `telemetry` is enabled) and the flight log (when `log_path` is set).

    Each is optional; a failure to open one is logged, never raised. `stack` stops them. The log carries
    the Foxglove 3-D scene; `true_roof` (SITL) adds the world's roof to it. `live` (started by the
    caller, SITL) gets the streams and events too.
    """
    out = Outputs()
    if telemetry is not None and telemetry.enabled:
        try:
            from uamflight.telemetry.zenoh import TelemetryPublisher

            publisher = TelemetryPublisher(vehicle_id, telemetry, loop=asyncio.get_running_loop())
            await asyncio.to_thread(publisher.start)  # waits for peers: off the loop
            stack.push_async_callback(asyncio.to_thread, publisher.stop)
            out.publisher = publisher
        except Exception as exc:
            logger.warning("telemetry is off: %s", exc)
    if log_path is not None:
        try:
            from uamflight.telemetry.log import FlightLog
            from uamflight.telemetry.scene import SceneBuilder

            depth = {} if log_queue_depth is None else {"queue_depth": log_queue_depth}
            meta = dict(log_metadata) if log_metadata is not None else {"vehicle": vehicle_id}
            scene = SceneBuilder(mission.vehicle, true_roof=true_roof)
            rotate_bytes = 0 if log_rotate_mb is None else round(log_rotate_mb * 1e6)
            log = FlightLog(log_path, metadata=meta, scene=scene, rotate_bytes=rotate_bytes, **depth)
            log.start()
            # Off the loop: the stop waits for the writer process to finish the file.
            stack.push_async_callback(asyncio.to_thread, log.stop, log_drain_s)
            out.log = log
        except Exception as exc:
            logger.warning("flight log is off: %s", exc)
    if out.publisher is not None or out.log is not None or live is not None:
        from uamflight.telemetry_feed import MissionTelemetry

        out.tap = MissionTelemetry(mission, out.publisher, out.log, live)
    return out


async def guarded(name: str, coro: Awaitable[object]) -> None:
    """A helper task that may fail without taking the TaskGroup (and so the mission) down with it."""
    try:
        await coro
    except SimEnded:
        return  # the simulated world ended (after the mission): nothing more to do
    except Exception:
        logger.exception("task %s failed; the mission goes on (its own checks see a dead link)", name)


async def fly(
    mission: Mission,
    helpers: Helpers,
    *,
    outputs: Outputs | None = None,
    lifecycle: Lifecycle | None = None,
    guard_helpers: bool = True,
    on_mission_end: Callable[[], None] | None = None,
) -> MissionResult:
    """Fly `mission` with `helpers` (the backends' own tasks, by task name) beside it; its result.

    `guard_helpers`: a helper's failure is logged and the mission goes on, its own checks seeing the dead
    link (the drone). False where a helper is the world itself (the in-process simulator): its failure
    then ends the run. `on_mission_end` runs in the mission task the moment the mission ends (the
    simulator stops its physics there, on the step the mission ended). Helpers are cancelled after.
    """
    async with asyncio.TaskGroup() as tg:
        tasks = [
            tg.create_task(guarded(name, coro) if guard_helpers else coro, name=name)
            for name, coro in helpers.items()
        ]
        if outputs is not None and outputs.tap is not None:
            tasks.append(tg.create_task(guarded("telemetry.tap", outputs.tap.run()), name="telemetry.tap"))
        if lifecycle is not None and lifecycle.needs_watchdog():
            dog = guarded("sd.watchdog", lifecycle.watchdog(mission))
            tasks.append(tg.create_task(dog, name="sd.watchdog"))
        main = tg.create_task(_run_mission(mission, lifecycle, on_mission_end), name="mission")
        await asyncio.wait({main})
        if outputs is not None:
            outputs.final_sample()
        for t in tasks:
            t.cancel()
    res = mission.result
    if lifecycle is not None:
        lifecycle.notify.stopping(f"mission {res.outcome} {res.reason}".strip())
    return res


async def _run_mission(
    mission: Mission, lifecycle: Lifecycle | None, on_end: Callable[[], None] | None
) -> None:
    try:
        await (mission.run() if lifecycle is None else lifecycle.run_mission(mission))
    finally:
        if on_end is not None:
            on_end()
