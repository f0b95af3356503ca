"""A default executor for the event loop that never waits for a stuck MAVSDK call at shutdown.

mavsdk.asyncio runs every plugin call as a blocking C++ call in the loop's default executor. A call
whose system went away (link lost, MAVSDK destroyed mid-call) can block its thread forever; with the
stdlib ThreadPoolExecutor the loop's shutdown (and the interpreter's exit) then joins that thread
forever. Here the workers are daemon threads, shutdown does not join, and a call never waits for a busy
worker: with none idle, a new one starts. A stuck call costs one parked thread, never the process.
Callers bound every call with `asyncio.timeout` anyway.

Idle workers are reused. A thread per call (as this executor first did) cost the loop a thread start
for each of the 20 Hz setpoints: `Thread.start` blocks its caller until the thread runs, 3 % of the app's
samples in a profile of `uamflight run`, and once a 12 ms stall of the loop.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import queue
import threading
from collections.abc import Callable
from typing import Any

from uamflight.osthread import name_this_thread

_Job = tuple[concurrent.futures.Future[Any], Callable[..., Any], tuple[Any, ...], dict[str, Any]]
#: More idle workers than this end themselves: a burst of calls does not leave a crowd parked.
MAX_IDLE_WORKERS = 4


class DaemonExecutor(concurrent.futures.ThreadPoolExecutor):
    """A ThreadPoolExecutor by type (asyncio insists), daemon workers that never block a submit."""

    def __init__(self) -> None:
        super().__init__(max_workers=1)
        self._closed = False
        self._jobs: queue.SimpleQueue[_Job | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._settled = threading.Condition(self._lock)  # notified when the last call in flight ends
        self._idle = 0
        self._in_flight = 0  # submitted and not yet ended: queued or inside its call
        self.started_workers = 0

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> concurrent.futures.Future[Any]:
        if self._closed:
            raise RuntimeError("executor is shut down")
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        with self._lock:
            self._in_flight += 1
            spawn = self._idle == 0
            if not spawn:
                self._idle -= 1  # this job is that worker's: a second submit must not count on it too
        self._jobs.put((fut, fn, args, kwargs))
        if spawn:
            self.started_workers += 1
            threading.Thread(target=self._work, name="mavsdk-call", daemon=True).start()
        return fut

    def _work(self) -> None:
        name_this_thread("uam-executor")  # the loop's default executor: MAVSDK calls, to_thread
        while True:
            job = self._jobs.get()
            if job is None:
                return
            fut, fn, args, kwargs = job
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(fn(*args, **kwargs))
                except BaseException as exc:  # handed to the awaiting coroutine, as ThreadPoolExecutor does
                    fut.set_exception(exc)
            del job, fut, fn, args, kwargs  # a parked worker must not keep the last call's objects alive
            with self._lock:
                self._in_flight -= 1
                if self._in_flight == 0:
                    self._settled.notify_all()
                if self._closed or self._idle >= MAX_IDLE_WORKERS:
                    return
                self._idle += 1

    @property
    def in_flight(self) -> int:
        """Calls submitted and not yet ended (queued, or inside their blocking call)."""
        with self._lock:
            return self._in_flight

    def wait_settled(self, timeout_s: float) -> bool:
        """Block (a thread, never the loop) until no call is in flight; False if one still is at timeout_s."""
        with self._settled:
            return self._settled.wait_for(lambda: self._in_flight == 0, timeout=timeout_s)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._closed = True  # never joins: a call stuck in MAVSDK must not hang the shutdown
            idle, self._idle = self._idle, 0
        for _ in range(idle):
            self._jobs.put(None)


def install_on_running_loop() -> DaemonExecutor:
    """Make the running loop's default executor a DaemonExecutor (once); return it."""
    loop = asyncio.get_running_loop()
    current = getattr(loop, "_default_executor", None)
    if isinstance(current, DaemonExecutor):
        return current
    executor = DaemonExecutor()
    loop.set_default_executor(executor)
    return executor
