"""Composition root on the drone: config -> backends -> the mission and its helpers in one TaskGroup.

`uamflight run --config /etc/uamflight/flight.yaml` (the systemd service) builds the Flight (MAVSDK) and
Arms (Feetech) backends on the RealClock, or the in-process simulator when the config says `sim` (tests),
and runs the mission with telemetry and the flight log beside it; neither of those can break the flight.

`Lifecycle` is the service behaviour, shared with `uamflight sim` so SITL tests it:
- SIGTERM/SIGINT on the ground (before take-off): stop the mission, torque off, disarm, exit 0 at once.
  In the air: the mission's abort path (fly home, land), then exit 0. A second signal is logged, ignored.
- sd_notify: STATUS per phase, READY once preflight passed (links and servos up), WATCHDOG from the
  mission heartbeat (`sdnotify.watchdog_loop`), STOPPING on a stop request.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, cast

from uamflight.clock import RealClock, clock_timeout
from uamflight.config import AppConfig, load_app, load_mission, load_vehicle
from uamflight.errors import ConfigError, UamError
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.ports import Arms, Clock, Flight
from uamflight.reasons import Reason
from uamflight.sdnotify import SdNotify, watchdog_loop

logger = logging.getLogger(__name__)

EXIT_OK, EXIT_FAILED, EXIT_ABORTED = 0, 1, 3
GROUND_PHASES = (None, "preflight")  # nothing has spun up yet: stopping is safe at once
LANDING_PHASES = ("land", "failsafe", "done")  # already coming down: let it finish
STOP_STEP_TIMEOUT_S = 5.0
MARKER_NAME = "mission-active"


class Lifecycle:
    """Signals, sd_notify and the ground stop around one Mission (see the module docstring)."""

    def __init__(self, notify: SdNotify | None = None) -> None:
        self.notify = notify if notify is not None else SdNotify()
        self.phase: str | None = None
        self.stop_signal: str | None = None
        self.stopped_on_ground = False
        self.on_stop: list[Callable[[], None]] = []  # e.g. the debug stall's release
        self._mission: Mission | None = None
        self._task: asyncio.Task[Any] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def phase_hook(self, then: PhaseHook | None = None) -> PhaseHook:
        def hook(name: str, t_s: float) -> None:
            self.phase = name
            if name == "takeoff":  # preflight passed: the links answer and the servos hold with torque on
                self.notify.ready(f"{name} at t {t_s:.1f} s")
            else:
                self.notify.status(f"{name} at t {t_s:.1f} s")
            if then is not None:
                then(name, t_s)

        return hook

    def install_signals(self) -> None:
        self._loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            self._loop.add_signal_handler(sig, self._on_signal, sig)

    def remove_signals(self) -> None:
        if self._loop is not None:
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._loop.remove_signal_handler(sig)
            self._loop = None

    def _on_signal(self, sig: int) -> None:
        name = signal.Signals(sig).name
        if self.stop_signal is not None:
            logger.warning("%s again while stopping (%s): ignored; the vehicle lands first", name, self.phase)
            return
        self.stop_signal = name
        for release in self.on_stop:
            release()
        if self.phase in GROUND_PHASES:
            self.stopped_on_ground = True
            logger.warning("%s on the ground: stopping (torque off, disarm)", name)
            self.notify.stopping(f"{name}: stopping on the ground")
            if self._task is not None:
                self._task.cancel()
        elif self.phase in LANDING_PHASES:
            logger.warning("%s during %s: already coming down, finishing that first", name, self.phase)
            self.notify.stopping(f"{name}: finishing {self.phase}, then exit")
        else:
            logger.warning("%s in the air (%s): aborting, the vehicle flies home and lands", name, self.phase)
            self.notify.stopping(f"{name}: flying home to land, then exit")
            if self._mission is not None:
                self._mission.abort(Reason.SHUTDOWN_SIGNAL, f"{name} in flight: flew home and landed")

    async def fly(self, mission: Mission) -> None:
        """Run the mission; a ground stop cancels it and leaves torque off and the vehicle disarmed."""
        self._mission = mission
        if self.stop_signal is None:
            task = asyncio.get_running_loop().create_task(mission.run(), name="mission.run")
            self._task = task
            try:
                await task
            except asyncio.CancelledError:
                me = asyncio.current_task()
                if not (self.stopped_on_ground and task.cancelled() and (me is None or me.cancelling() == 0)):
                    raise
            else:
                return
        res = mission.result
        res.end_open_phase(mission.ctx.clock.now())
        res.outcome, res.reason = "aborted", Reason.SHUTDOWN_SIGNAL
        res.message = f"{self.stop_signal} on the ground: stopped before take-off"
        ctx = mission.ctx
        res.disarmed = await stop_on_ground(ctx.flight, ctx.arms, ctx.clock)

    def debug_stall(
        self, flight: Flight, clock: Clock, at_s: float, for_wall_s: float
    ) -> tuple[Flight, Clock]:
        """The mission's ports with a `StallGate` in them (test hook); a stop signal releases the stall."""

        def stalled() -> None:
            logger.warning("debug: the mission stalls at t %.2f s for %.1f s wall", clock.now(), for_wall_s)
            self.notify.status(f"debug: mission stalled at t {clock.now():.1f} s")

        gate = StallGate(clock, at_s, for_wall_s, stalled)
        self.on_stop.append(gate.release)
        return stalling(flight, clock, gate)

    async def watchdog(self, mission: Mission) -> None:
        guidance = mission.ctx.guidance
        await watchdog_loop(self.notify, lambda: guidance.last_beat_s)


async def stop_on_ground(flight: Flight, arms: Arms, clock: Clock) -> bool:
    """Torque off, then disarm if armed; each step bounded and best effort. True when disarmed."""

    async def disarm() -> None:
        if flight.state().armed:
            await flight.disarm()

    for what, step in (("torque off", arms.disable), ("disarm", disarm)):
        try:
            async with clock.timeout(STOP_STEP_TIMEOUT_S):
                await step()
        except (UamError, TimeoutError) as exc:
            logger.warning("ground stop: %s failed: %s", what, exc)
    try:
        return not flight.state().armed
    except UamError:
        return False


# --- a debug hook: a control loop that gets stuck (tests of the watchdog and of the ground stop) -------


class StallGate:
    """From mission time `at_s` on, every mission await through the gate hangs for `for_wall_s` wall seconds.

    The event loop keeps running (the watchdog task, the physics in SITL); only the mission's tasks are
    stuck, and they ignore their phase timeouts meanwhile, as a blocking call would. A stop signal
    (`release()`) ends the stall early.
    """

    def __init__(self, clock: Clock, at_s: float, for_wall_s: float, on_stall: Callable[[], None]) -> None:
        self._clock, self.at_s, self.for_wall_s, self._on_stall = clock, at_s, for_wall_s, on_stall
        self._released = asyncio.Event()
        self._wall = RealClock()
        self._until: float | None = None

    def release(self) -> None:
        self._released.set()

    async def check(self) -> None:
        if self._released.is_set() or self._clock.now() < self.at_s:
            return
        if self._until is None:
            self._until = self._wall.now() + self.for_wall_s
            self._on_stall()
        cancelled = False
        while not self._released.is_set() and (left := self._until - self._wall.now()) > 0.0:
            try:
                async with asyncio.timeout(left):
                    await self._released.wait()
            except TimeoutError:
                break
            except asyncio.CancelledError:
                if self._released.is_set():
                    raise
                cancelled = True  # stuck: a timeout cannot interrupt it; delivered when it resumes
        if cancelled:
            raise asyncio.CancelledError


class _StallClock:
    def __init__(self, inner: Clock, gate: StallGate) -> None:
        self._inner, self._gate = inner, gate

    def now(self) -> float:
        return self._inner.now()

    async def sleep(self, dt_s: float) -> None:
        await self._gate.check()
        await self._inner.sleep(dt_s)

    async def sleep_until(self, t_s: float) -> None:
        await self._gate.check()
        await self._inner.sleep_until(t_s)

    def call_at(self, t_s: float, callback: Callable[[], None]) -> Any:
        return self._inner.call_at(t_s, callback)

    def timeout(self, dt_s: float) -> contextlib.AbstractAsyncContextManager[None]:
        return clock_timeout(self, dt_s)


class _StallFlight:
    def __init__(self, inner: Flight, gate: StallGate) -> None:
        self._inner, self._gate = inner, gate

    async def connect(self) -> None:
        await self._gate.check()
        await self._inner.connect()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def stalling(flight: Flight, clock: Clock, gate: StallGate) -> tuple[Flight, Clock]:
    """The mission's view of the world with the stall gate in its awaits."""
    return cast(Flight, _StallFlight(flight, gate)), cast(Clock, _StallClock(clock, gate))


# --- `uamflight run` ------------------------------------------------------------------------------------


async def _guarded(name: str, coro: Awaitable[object]) -> None:
    """A helper task that may fail without taking the TaskGroup (and so the mission) down with it."""
    try:
        await coro
    except Exception:
        logger.exception("task %s failed; the mission goes on (its own checks see a dead link)", name)


@dataclass
class Backends:
    flight: Flight
    arms: Arms
    clock: Clock
    helpers: dict[str, Coroutine[Any, Any, object]]  # the backends' own tasks, by task name
    # On exit the servos are released (torque off) unless this is set: landed on the roof, the vehicle
    # rests on its arms.
    hold_torque: list[bool] = field(default_factory=lambda: [False])


async def _open_backends(app: AppConfig, vehicle: Any, stack: contextlib.AsyncExitStack) -> Backends:
    """The backends the config names, opened; `stack` closes them (also when the run fails)."""
    if app.flight.type == "sim" or app.arms.type == "sim":
        if app.flight.type != app.arms.type:
            raise ConfigError(["flight and arms must both be sim, or both real (mavsdk + feetech)"])
        from sim.scenario import Scenario  # tests only: never imported on the drone
        from uamflight.backends.sim import SimBackend

        sb = SimBackend(vehicle, Scenario())
        stack.callback(sb.close)
        return Backends(sb.flight, sb.arms, sb.clock, {"sim.physics": sb.run()})
    from uamflight.backends.feetech.arms import FeetechArms
    from uamflight.backends.mavsdk import MavsdkFlight

    clock = RealClock()
    flight = await stack.enter_async_context(MavsdkFlight(app.flight, vehicle, clock))
    arms = FeetechArms(vehicle, app.arms, clock)
    await arms.open()
    b = Backends(flight, arms, clock, {"flight.link": flight.run(), "arms.bus": arms.run()})

    async def close_arms() -> None:
        await (arms.bus.close() if b.hold_torque[0] else arms.close())

    stack.push_async_callback(close_arms)
    return b


def _marker(state_dir: str | None) -> Path | None:
    d = state_dir or os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    return Path(d) / MARKER_NAME if d else None


def _touch(marker: Path | None) -> None:
    if marker is not None:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"pid {os.getpid()}\n")


async def _main(
    config: Path, marker: Path | None, recovering: bool, stall: tuple[float, float] | None
) -> tuple[int, bool]:
    """(exit code, whether the run ended cleanly: the vehicle is down in a known state)."""
    life = Lifecycle()
    life.install_signals()  # first: a stop during start-up must not kill us mid-way
    app = load_app(config)
    vehicle = load_vehicle(config.parent / app.vehicle_file)
    cfg = load_mission(config.parent / app.mission_file)
    if recovering:
        return await _recover(app, vehicle, life)
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(life.remove_signals)
        be = await _open_backends(app, vehicle, stack)
        flight, arms, clock = be.flight, be.arms, be.clock
        if app.flight.type == "sim":
            from sim.scenario import Scenario
            from uamflight.simrun import mission_for

            cfg = mission_for(Scenario(), cfg, None)
        m_flight, m_clock = (flight, clock) if stall is None else life.debug_stall(flight, clock, *stall)
        mission = Mission(m_flight, arms, m_clock, vehicle, cfg, on_phase=life.phase_hook(_log_phase))
        tap = await _outputs(app, mission, stack)
        _touch(marker)  # removed after an orderly end; found at start, it means we crashed in a mission
        async with asyncio.TaskGroup() as tg:
            tasks = [tg.create_task(_guarded(n, c), name=n) for n, c in be.helpers.items()]
            if tap is not None:
                tasks.append(tg.create_task(_guarded("telemetry.tap", tap.run()), name="telemetry.tap"))
            tasks.append(tg.create_task(life.watchdog(mission), name="sd.watchdog"))
            fly = tg.create_task(life.fly(mission), name="mission")
            await asyncio.wait({fly})
            if tap is not None:
                tap.sample()  # the final phase and outcome go out too
            for t in tasks:
                t.cancel()
        res = mission.result
        life.notify.stopping(f"mission {res.outcome} {res.reason}".strip())
        be.hold_torque[0] = res.outcome == "landed"
    logger.warning("mission %s: %s %s", res.outcome, res.reason, res.message)
    clean = res.outcome == "landed" or res.disarmed
    if res.outcome == "landed" or res.reason == "shutdown_signal":
        return (EXIT_OK if clean else EXIT_FAILED), clean
    return (EXIT_ABORTED if res.outcome == "aborted" and clean else EXIT_FAILED), clean


async def _outputs(app: AppConfig, mission: Mission, stack: contextlib.AsyncExitStack) -> Any:
    """Telemetry and the flight log: each optional, and a failure to open one is logged, not raised."""
    publisher = log = None
    if app.telemetry.enabled:
        try:
            from uamflight.telemetry.zenoh import TelemetryPublisher

            publisher = TelemetryPublisher(app.vehicle_id, app.telemetry, loop=asyncio.get_running_loop())
            await asyncio.to_thread(publisher.start)  # waits for peers: off the loop
            stack.push_async_callback(asyncio.to_thread, publisher.stop)
        except Exception as exc:
            logger.warning("telemetry is off: %s", exc)
            publisher = None
    if app.log_dir is not None:
        try:
            from uamflight.telemetry.log import FlightLog

            name = datetime.now(UTC).strftime("flight-%Y%m%d-%H%M%S.mcap")  # a file name, not control
            log = FlightLog(Path(app.log_dir) / name, metadata={"vehicle": app.vehicle_id})
            log.start()
            stack.callback(log.stop)
        except Exception as exc:
            logger.warning("flight log is off: %s", exc)
            log = None
    if publisher is None and log is None:
        return None
    from uamflight.taps import MissionTap

    return MissionTap(mission, publisher, log)


async def _recover(app: AppConfig, vehicle: Any, life: Lifecycle) -> tuple[int, bool]:
    """After an unclean exit (crash, watchdog kill) never start a new mission on our own.

    Airborne: land where we are (PX4's offboard-loss failsafe may already be doing so), then disarm.
    The arms are left as they are: the vehicle may be resting on them on the roof.
    """
    logger.error("the last run did not end cleanly (crash marker): landing/disarming only, no mission")
    life.notify.status("recovery after an unclean exit: no new mission")
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(life.remove_signals)
        be = await _open_backends(app, vehicle, stack)
        be.hold_torque[0] = True  # the arms are left as they are
        flight, clock = be.flight, be.clock
        async with asyncio.TaskGroup() as tg:
            tasks = [tg.create_task(_guarded(n, c), name=n) for n, c in be.helpers.items()]
            await flight.connect()
            st = flight.state()
            if st.armed and not st.landed:
                await flight.land()
                async with clock.timeout(120.0):
                    while not flight.state().landed:
                        await clock.sleep(0.1)
            if flight.state().armed:
                await flight.disarm()
            down = not flight.state().armed
            for t in tasks:
                t.cancel()
    return (EXIT_OK if down else EXIT_FAILED), down


def _log_phase(name: str, t_s: float) -> None:
    logger.warning("[%7.2f s] %s", t_s, name)


def run_app(config: Path, state_dir: str | None = None, stall: tuple[float, float] | None = None) -> int:
    """Fly one mission (or, after a crash in one, only bring the vehicle down); the exit code."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    marker = _marker(state_dir)
    recovering = marker is not None and marker.exists()
    code, clean = asyncio.run(_main(config, marker, recovering, stall))
    if marker is not None and clean:
        marker.unlink(missing_ok=True)  # an orderly end: the next start may fly again
    return code
