"""Fan-out of one sample stream (gyro, motors, joints) to bounded per-subscriber queues.

The producer (a physics step, a MAVSDK subscriber) never blocks: a full subscriber queue drops the
sample and counts it. `close()` ends every subscriber's iteration. Used by the sim and MAVSDK backends.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Generic, TypeVar

T = TypeVar("T")
#: Per-subscriber queue bound; at 250 Hz this is 40 s of samples before one is dropped.
QUEUE_SIZE = 10_000
_END = object()


class Topic(Generic[T]):
    def __init__(self, queue_size: int = QUEUE_SIZE) -> None:
        self.queues: list[asyncio.Queue[object]] = []
        self.queue_size = queue_size
        self.dropped = 0
        self.published = 0
        self.closed = False

    def publish(self, item: T) -> None:
        self.published += 1
        for q in self.queues:
            if q.full():
                self.dropped += 1
            else:
                q.put_nowait(item)

    def close(self) -> None:
        self.closed = True
        for q in self.queues:
            if q.full():
                q.get_nowait()  # the end marker must get through
                self.dropped += 1
            q.put_nowait(_END)

    async def subscribe(self) -> AsyncIterator[T]:
        if self.closed:
            return
        q: asyncio.Queue[object] = asyncio.Queue(self.queue_size)
        self.queues.append(q)
        try:
            while True:
                item = await q.get()
                if item is _END:
                    return
                yield item  # type: ignore[misc]
        finally:
            self.queues.remove(q)
