"""Fan-out of one sample stream (gyro, motors, joints) to bounded per-subscriber queues.

The producer (a physics step, a MAVSDK subscriber) never blocks: a full subscriber queue drops the
sample and counts it. `close()` ends every subscriber's iteration once it has read what was queued.
Used by the sim and MAVSDK backends. A deque and one waiter future per subscriber rather than an
asyncio.Queue: this runs for every sample at up to 250 Hz x the SITL's real-time factor, and a
Queue's put/get cost about twice as much.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import AsyncIterator
from typing import Generic, TypeVar

T = TypeVar("T")
#: Per-subscriber queue bound; at 250 Hz this is 40 s of samples before one is dropped.
QUEUE_SIZE = 10_000


class _Subscriber(Generic[T]):
    __slots__ = ("closed", "items", "waiter")

    def __init__(self) -> None:
        self.items: deque[T] = deque()
        self.waiter: asyncio.Future[None] | None = None
        self.closed = False

    def wake(self) -> None:
        w = self.waiter
        if w is not None:
            self.waiter = None
            if not w.done():
                w.set_result(None)


class FanOut(Generic[T]):
    def __init__(self, queue_size: int = QUEUE_SIZE) -> None:
        self.subscribers: list[_Subscriber[T]] = []
        self.queue_size = queue_size
        self.dropped = 0
        self.published = 0
        self.closed = False

    def publish(self, item: T) -> None:
        self.published += 1
        for s in self.subscribers:
            if len(s.items) >= self.queue_size:
                self.dropped += 1
                continue
            s.items.append(item)
            if s.waiter is not None:
                s.wake()

    def close(self) -> None:
        self.closed = True
        for s in self.subscribers:
            s.closed = True
            s.wake()

    async def subscribe(self) -> AsyncIterator[T]:
        if self.closed:
            return
        s: _Subscriber[T] = _Subscriber()
        self.subscribers.append(s)
        loop = asyncio.get_running_loop()
        items = s.items
        try:
            while True:
                while items:
                    yield items.popleft()
                if s.closed:
                    return
                s.waiter = waiter = loop.create_future()
                await waiter
        finally:
            self.subscribers.remove(s)
