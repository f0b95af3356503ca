"""Clocks: the event loop's (on the drone) and a lockstep simulation clock (SITL).

Nothing else in the app reads time: a phase timeout must run on sim time in SITL, so it uses
`Clock.timeout`, not `asyncio.timeout` (which runs on the wall clock).
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager

from uamflight.ports import Clock, TimerHandle


@asynccontextmanager
async def clock_timeout(clock: Clock, dt_s: float) -> AsyncIterator[None]:
    """Cancel the current task when `dt_s` has passed on `clock`; raise TimeoutError then."""
    task = asyncio.current_task()
    if task is None:
        raise RuntimeError("clock_timeout needs a running task")
    fired = False

    def _expire() -> None:
        nonlocal fired
        fired = True
        task.cancel()

    handle = clock.call_at(clock.now() + dt_s, _expire)
    try:
        yield
    except asyncio.CancelledError:
        if fired and task.uncancel() == 0:
            raise TimeoutError(f"timed out after {dt_s:g} s") from None
        raise
    finally:
        handle.cancel()


class RealClock:
    """Monotonic time [s], on the event loop's base: `time.monotonic()`, which asyncio's own loop.time() is.

    Read here rather than as loop.time(): uvloop's (`event_loop: uvloop`) has millisecond resolution and is
    read once per loop iteration, which would quantize the samples' stamps and the gyro path's latency.
    `call_at` takes the same base. uvloop rounds a timer's delay to whole milliseconds: its timers fire up
    to a millisecond early or late (measured: -1.3..+1.5 ms around 0.5-12 ms sleeps; asyncio's +0.1..+2.6
    on the same host), inside every timeout this app sets (the servo replies' margin is 4 ms)."""

    def __init__(self) -> None:
        self._loop = asyncio.get_running_loop()

    def now(self) -> float:
        return time.monotonic()

    async def sleep(self, dt_s: float) -> None:
        await asyncio.sleep(max(0.0, dt_s))

    async def sleep_until(self, t_s: float) -> None:
        await asyncio.sleep(max(0.0, t_s - time.monotonic()))

    def call_at(self, t_s: float, callback: Callable[[], None]) -> TimerHandle:
        return self._loop.call_at(t_s, callback)

    def timeout(self, dt_s: float) -> AbstractAsyncContextManager[None]:
        return clock_timeout(self, dt_s)


class _SimTimer:
    __slots__ = ("callback", "cancelled", "on_close")

    def __init__(self, callback: Callable[[], None]) -> None:
        self.callback = callback
        self.cancelled = False
        self.on_close: Callable[[], None] | None = None

    def cancel(self) -> None:
        self.cancelled = True


class SimClock:
    """Time that moves only when the simulator calls `advance_to`.

    Sleepers and timers sit in a heap keyed by their deadline; `advance_to(t)` fires every one due by
    t in deadline order. `close()` fails every remaining sleeper with `SimEnded` so no task waits
    forever on a time that never comes.
    """

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t = t0_s
        self._heap: list[tuple[float, int, _SimTimer]] = []
        self._seq = itertools.count()
        self._closed = False

    def now(self) -> float:
        return self._t

    @property
    def closed(self) -> bool:
        return self._closed

    def next_deadline(self) -> float | None:
        while self._heap and self._heap[0][2].cancelled:
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None

    def call_at(self, t_s: float, callback: Callable[[], None]) -> _SimTimer:
        timer = _SimTimer(callback)
        if self._closed:
            timer.cancelled = True
            return timer
        heapq.heappush(self._heap, (t_s, next(self._seq), timer))
        return timer

    async def sleep_until(self, t_s: float) -> None:
        if self._closed:
            raise SimEnded("the simulation has ended")
        if t_s <= self._t:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()

        def _wake() -> None:
            if not fut.done():
                fut.set_result(None)

        def _end() -> None:
            if not fut.done():
                fut.set_exception(SimEnded("the simulation has ended"))

        timer = self.call_at(t_s, _wake)
        timer.on_close = _end
        try:
            await fut
        finally:
            timer.cancel()

    async def sleep(self, dt_s: float) -> None:
        await self.sleep_until(self._t + max(0.0, dt_s))

    def timeout(self, dt_s: float) -> AbstractAsyncContextManager[None]:
        return clock_timeout(self, dt_s)

    def advance_to(self, t_s: float) -> bool:
        """Move time to `t_s` and fire every timer due by then (in deadline order); True if any fired."""
        heap = self._heap
        fired = False
        while heap and heap[0][0] <= t_s:
            deadline, _, timer = heapq.heappop(heap)
            if timer.cancelled:
                continue
            self._t = max(self._t, deadline)
            timer.callback()
            fired = True
        self._t = max(self._t, t_s)
        return fired

    def close(self) -> None:
        """End of the run: wake every sleeper with `SimEnded`."""
        self._closed = True
        heap, self._heap = self._heap, []
        for _, _, timer in heap:
            if not timer.cancelled and timer.on_close is not None:
                timer.on_close()


class SimEnded(Exception):
    """Raised in a task that sleeps on a SimClock after the simulation ended."""


def wall_time_s() -> float:
    """Wall-clock seconds, for *reporting* how long a run took (never for control or timeouts)."""
    return time.perf_counter()
