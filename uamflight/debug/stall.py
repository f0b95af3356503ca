"""A control loop that gets stuck: the test hook behind the CLI's hidden `--debug-stall-at/--debug-stall-for`.

It tests the systemd watchdog (pings stop while the mission is stuck) and the ground stop (a stop signal
ends the stall). `stall_hook(at_s, for_wall_s)` is a `uamflight.runtime.PortsHook`: the composition
roots pass the mission's Flight and Clock through it, and only the CLI ever builds one.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from typing import Any, cast

from uamflight.clock import RealClock, clock_timeout
from uamflight.ports import Clock, Flight
from uamflight.service import Lifecycle

logger = logging.getLogger(__name__)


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


def stall_hook(at_s: float, for_wall_s: float) -> Callable[[Flight, Clock, Lifecycle], tuple[Flight, Clock]]:
    """The ports hook: from mission time `at_s` the mission hangs `for_wall_s`; a stop signal releases it."""

    def wrap(flight: Flight, clock: Clock, life: Lifecycle) -> tuple[Flight, Clock]:
        def stalled() -> None:
            logger.warning("debug: the mission stalls at t %.2f s for %.1f s wall", clock.now(), for_wall_s)
            life.notify.status(f"debug: mission stalled at t {clock.now():.1f} s")

        gate = StallGate(clock, at_s, for_wall_s, stalled)
        life.on_stop.append(gate.release)
        return stalling(flight, clock, gate)

    return wrap
