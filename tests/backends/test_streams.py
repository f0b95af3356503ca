"""uamflight.streams.FanOut: fan-out, bounded queues with a drop counter, close after the queued items."""

from __future__ import annotations

import asyncio

from uamflight.streams import FanOut


async def test_every_subscriber_gets_every_sample_in_order_then_the_end() -> None:
    topic: FanOut[int] = FanOut()
    got: tuple[list[int], list[int]] = ([], [])

    async def reader(out: list[int]) -> None:
        async for x in topic.subscribe():
            out.append(x)

    async with asyncio.TaskGroup() as tg:
        for out in got:
            tg.create_task(reader(out))
        await asyncio.sleep(0)  # both subscribed
        for i in range(5):
            topic.publish(i)
            if i == 2:
                await asyncio.sleep(0)  # delivered while waiting, and queued while not
        topic.close()
    assert got == ([0, 1, 2, 3, 4], [0, 1, 2, 3, 4])
    assert topic.published == 5 and topic.dropped == 0 and not topic.subscribers


async def test_a_full_queue_drops_and_counts_and_close_still_ends_it() -> None:
    topic: FanOut[int] = FanOut(queue_size=3)
    it = topic.subscribe()
    first = asyncio.ensure_future(it.__anext__())
    await asyncio.sleep(0)
    for i in range(6):  # the reader is not running: 0, 1, 2 queued, 3..5 dropped
        topic.publish(i)
    topic.close()
    rest = [await first] + [x async for x in it]
    assert rest == [0, 1, 2]
    assert topic.dropped == 3 and topic.published == 6


async def test_subscribing_to_a_closed_topic_ends_at_once() -> None:
    topic: FanOut[int] = FanOut()
    topic.close()
    assert [x async for x in topic.subscribe()] == []


async def test_a_cancelled_subscriber_is_removed_and_publishing_goes_on() -> None:
    topic: FanOut[int] = FanOut()

    async def reader() -> None:
        async for _ in topic.subscribe():
            pass

    task = asyncio.ensure_future(reader())
    await asyncio.sleep(0)
    assert len(topic.subscribers) == 1
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
    assert topic.subscribers == []
    topic.publish(1)  # no subscriber: counted, not queued
    assert topic.published == 1 and topic.dropped == 0
