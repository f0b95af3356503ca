"""The systemd behaviour around one Mission: signals, sd_notify and the ground stop.

Shared by `uamflight run` (the service) and `uamflight sim` (so SITL tests it):
- SIGTERM/SIGINT on the ground (before take-off): stop the mission, torque off, disarm, exit 0 at once.
  In the air: the mission's abort path (fly home, land), then exit 0. A second signal is logged, ignored.
- sd_notify: STATUS per phase, READY once preflight passed (links and servos up), WATCHDOG from the
  mission heartbeat (`sdnotify.watchdog_loop`), STOPPING on a stop request and at the end.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Callable
from typing import Any

from uamflight.errors import UamError
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.ports import Arms, Clock, Flight
from uamflight.reasons import Reason
from uamflight.sdnotify import SdNotify, watchdog_loop

logger = logging.getLogger(__name__)

GROUND_PHASES = (None, "preflight")  # nothing has spun up yet: stopping is safe at once
LANDING_PHASES = ("land", "failsafe", "done")  # already coming down: let it finish
STOP_STEP_TIMEOUT_S = 5.0


class Lifecycle:
    """Signals, sd_notify and the ground stop around one Mission (see the module docstring)."""

    def __init__(self, notify: SdNotify | None = None) -> None:
        self.notify = notify if notify is not None else SdNotify()
        self.phase: str | None = None
        self.stop_signal: str | None = None
        self.stopped_on_ground = False
        self.on_stop: list[Callable[[], None]] = []  # run on the first stop signal (a debug stall's release)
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

    async def run_mission(self, mission: Mission) -> None:
        """Run the mission; a ground stop cancels it and leaves torque off and the vehicle disarmed.

        The mission runs in the calling task, not in a task of its own: the task structure is then the
        same as without a lifecycle, so `uamflight sim` (a service) flies a scenario exactly as the
        campaign's workers (none) do. A ground stop cancels this task and takes that one cancel back.
        """
        self._mission = mission
        if self.stop_signal is None:
            me = asyncio.current_task()
            self._task = me
            try:
                await mission.run()
            except asyncio.CancelledError:
                # Ours (a ground stop) is the only cancel: anything else (the TaskGroup ending) goes on up.
                if not (self.stopped_on_ground and me is not None and me.uncancel() == 0):
                    raise
            else:
                return
            finally:
                self._task = None
        ports = mission.ports
        disarmed = await stop_on_ground(ports.flight, ports.arms, ports.clock)
        mission.stopped_on_ground(f"{self.stop_signal} on the ground: stopped before take-off", disarmed)

    def needs_watchdog(self) -> bool:
        """systemd asked for watchdog pings (WATCHDOG_USEC): the watchdog task has something to do."""
        return self.notify.enabled and self.notify.watchdog_s is not None

    async def watchdog(self, mission: Mission) -> None:
        await watchdog_loop(self.notify, lambda: mission.status().last_beat_s)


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
