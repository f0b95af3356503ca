"""The MAVSDK-thread -> loop inbox: order kept, one wake-up per batch, lazy messages ride along."""

from __future__ import annotations

import asyncio
import threading

from uamflight.backends.mavsdk.inbox import Inbox


def _from_thread(fn: object) -> None:
    t = threading.Thread(target=fn)  # type: ignore[arg-type]
    t.start()
    t.join()


def test_a_burst_from_another_thread_is_one_wake_up_in_arrival_order() -> None:
    async def main() -> None:
        inbox = Inbox(asyncio.get_running_loop(), lazy_wake_s=10.0)
        got: list[tuple[str, int]] = []
        gyro = inbox.callback(lambda x: got.append(("gyro", x)), urgent=True)
        motors = inbox.callback(lambda x: got.append(("motors", x)))

        def burst() -> None:
            for i in range(5):
                motors(i, None)
                gyro(i, None)

        _from_thread(burst)
        await asyncio.sleep(0.01)
        assert got == [(k, i) for i in range(5) for k in ("motors", "gyro")]
        assert inbox.wakeups == 1 and inbox.items == 10

    asyncio.run(main())


def test_lazy_messages_wait_for_the_next_urgent_one() -> None:
    async def main() -> None:
        inbox = Inbox(asyncio.get_running_loop(), lazy_wake_s=10.0)
        got: list[str] = []
        lazy = inbox.callback(got.append)
        urgent = inbox.callback(got.append, urgent=True)
        _from_thread(lambda: lazy("heartbeat", None))
        await asyncio.sleep(0.02)
        assert got == []  # not woken for it
        _from_thread(lambda: urgent("gyro", None))
        await asyncio.sleep(0.02)
        assert got == ["heartbeat", "gyro"]

    asyncio.run(main())


def test_a_lazy_message_wakes_the_loop_once_the_last_wake_up_is_old() -> None:
    async def main() -> None:
        inbox = Inbox(asyncio.get_running_loop(), lazy_wake_s=0.01)
        got: list[str] = []
        lazy = inbox.callback(got.append)
        await asyncio.sleep(0.02)
        _from_thread(lambda: lazy("position", None))
        await asyncio.sleep(0.02)
        assert got == ["position"]

    asyncio.run(main())


def test_a_handler_error_is_kept_for_the_owner_and_stops_the_drain() -> None:
    async def main() -> None:
        inbox = Inbox(asyncio.get_running_loop(), lazy_wake_s=10.0)
        got: list[int] = []

        def handler(x: int) -> None:
            if x == 1:
                raise RuntimeError("a bug")
            got.append(x)

        cb = inbox.callback(handler, urgent=True)
        _from_thread(lambda: [cb(i, None) for i in range(3)])
        await asyncio.sleep(0.01)
        assert got == [0]
        assert isinstance(inbox.error, RuntimeError)
        inbox.drain()  # stays stopped: the owner raises the error
        assert got == [0]

    asyncio.run(main())


def test_put_after_the_loop_closed_does_not_raise() -> None:
    loop = asyncio.new_event_loop()
    inbox = Inbox(loop, lazy_wake_s=0.0)
    loop.close()
    inbox.put(print, "late", urgent=True)  # MAVSDK's thread after the run: must not raise
    assert inbox.wakeups == 0
