"""MAVSDK's callback thread -> the event loop, one wake-up for many messages.

mavsdk.asyncio hands each message of a subscription over with its own `call_soon_threadsafe` (a write to
the loop's self-pipe from MAVSDK's thread, a read on the loop) into its own asyncio.Queue, read by its own
async generator in its own task. At 250 Hz gyro, 100 Hz motor outputs and 50 Hz position and attitude,
that hand-over was the largest single cost of `uamflight run` in a profile (the self-pipe alone 10 % of
its samples). Here every stream's callback appends (handler, message) to one deque; only an urgent
message (the gyro, which the observer waits for) wakes the loop, and only when no wake-up is pending.
The others ride along with the next gyro wake-up, in arrival order. If the urgent stream stops, a lazy
message wakes the loop itself once `lazy_wake_s` passed since the last wake-up, and the owner's watchdog
calls `drain()` on its own tick, so nothing waits longer than that tick.

`put` runs on MAVSDK's thread and must never raise (MAVSDK would print and drop). `drain` runs on the
loop and calls the handlers there, so the store's state is only ever touched by the loop. A handler that
raises stops the drain and is kept in `error`, for the owner's task to raise (a callback of the loop
would only have its exception logged): the messages after it stay queued.
"""

from __future__ import annotations

import asyncio
import collections
import time
from collections.abc import Callable
from typing import Any

Handler = Callable[[Any], None]


class Inbox:
    def __init__(self, loop: asyncio.AbstractEventLoop, lazy_wake_s: float) -> None:
        self._loop = loop
        self._lazy_wake_s = lazy_wake_s
        self._items: collections.deque[tuple[Handler, Any]] = collections.deque()
        self._scheduled = False
        self._last_wake_s = time.monotonic()
        self.wakeups = 0
        self.items = 0
        self.error: BaseException | None = None

    # --- MAVSDK's callback thread ----------------------------------------------------------------------
    def put(self, handler: Handler, item: Any, urgent: bool) -> None:
        self._items.append((handler, item))
        if self._scheduled:
            return
        now = time.monotonic()
        if urgent or now - self._last_wake_s >= self._lazy_wake_s:
            self._scheduled = True
            self._last_wake_s = now
            try:
                self._loop.call_soon_threadsafe(self.drain)
            except RuntimeError:
                self._scheduled = False  # the loop is closed: the run is over, nothing to deliver to

    def callback(self, handler: Handler, urgent: bool = False) -> Callable[[Any, Any], None]:
        """A MAVSDK sync-API callback `(data, user_data)` that puts its data here for `handler`."""
        put = self.put

        def cb(data: Any, _user_data: Any) -> None:
            put(handler, data, urgent)

        return cb

    # --- the loop --------------------------------------------------------------------------------------
    def drain(self) -> None:
        """Hand every queued message to its handler, in arrival order."""
        # Cleared first: a message appended from here on schedules its own wake-up (or is taken below).
        self._scheduled = False
        if self.error is not None:
            return
        self.wakeups += 1
        items = self._items
        try:
            while items:
                handler, item = items.popleft()
                self.items += 1
                handler(item)
        except Exception as exc:
            self.error = exc
