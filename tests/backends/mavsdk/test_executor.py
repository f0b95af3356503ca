"""The loop's default executor for MAVSDK calls: workers reused, never a wait behind a stuck call."""

from __future__ import annotations

import asyncio
import threading

from uamflight.backends.mavsdk.executor import MAX_IDLE_WORKERS, DaemonExecutor, install_on_running_loop


def test_sequential_calls_reuse_one_worker() -> None:
    ex = DaemonExecutor()
    threads = {ex.submit(threading.get_ident).result(timeout=2.0) for _ in range(50)}
    assert ex.started_workers <= 2  # the first worker may not be idle yet when the second call comes
    assert len(threads) == ex.started_workers
    ex.shutdown()


def test_a_stuck_call_never_blocks_the_next_one() -> None:
    ex = DaemonExecutor()
    release = threading.Event()
    stuck = ex.submit(release.wait, 30.0)
    assert ex.submit(lambda: 42).result(timeout=2.0) == 42
    assert not stuck.done()
    ex.shutdown()  # returns at once although a call is stuck
    release.set()
    assert stuck.result(timeout=2.0) is True


def test_a_burst_leaves_at_most_the_idle_cap_parked() -> None:
    ex = DaemonExecutor()
    gate = threading.Barrier(10, timeout=5.0)
    futs = [ex.submit(gate.wait) for _ in range(10)]  # ten at once: each needs its own worker
    for f in futs:
        f.result(timeout=5.0)
    assert ex.started_workers == 10
    deadline = threading.Event()
    for _ in range(100):
        if ex._idle <= MAX_IDLE_WORKERS:
            break
        deadline.wait(0.01)
    assert ex._idle <= MAX_IDLE_WORKERS
    ex.shutdown()


def test_an_exception_reaches_the_awaiting_coroutine() -> None:
    async def main() -> None:
        install_on_running_loop()
        loop = asyncio.get_running_loop()

        def fail() -> None:
            raise ValueError("from the C++ side")

        try:
            await loop.run_in_executor(None, fail)
        except ValueError as exc:
            assert "C++" in str(exc)
        else:
            raise AssertionError("no exception")
        assert await asyncio.to_thread(lambda: 7) == 7

    asyncio.run(main())
