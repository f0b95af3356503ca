"""A default executor for the event loop that never waits for a stuck MAVSDK call at shutdown.

mavsdk.asyncio runs every plugin call as a blocking C++ call in the loop's default executor. A call
whose system went away (link lost, MAVSDK destroyed mid-call) can block its thread forever; with the
stdlib ThreadPoolExecutor the loop's shutdown (and the interpreter's exit) then joins that thread
forever. Here each call gets its own daemon thread and shutdown does not join: a stuck call costs one
parked thread, never the process. Callers bound every call with `asyncio.timeout` anyway.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import threading
from collections.abc import Callable
from typing import Any

from uamflight.osthread import name_this_thread


class DaemonExecutor(concurrent.futures.ThreadPoolExecutor):
    """A ThreadPoolExecutor by type (asyncio insists), daemon threads per call by behaviour."""

    def __init__(self) -> None:
        super().__init__(max_workers=1)
        self._closed = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> concurrent.futures.Future[Any]:
        if self._closed:
            raise RuntimeError("executor is shut down")
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()

        def run() -> None:
            name_this_thread("uam-executor")  # the loop's default executor: MAVSDK calls, to_thread
            if not fut.set_running_or_notify_cancel():
                return
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # handed to the awaiting coroutine, as ThreadPoolExecutor does
                fut.set_exception(exc)

        threading.Thread(target=run, name="mavsdk-call", daemon=True).start()
        return fut

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._closed = True  # never joins: a call stuck in MAVSDK must not hang the shutdown


def install_on_running_loop() -> None:
    """Make the running loop's default executor a DaemonExecutor (once)."""
    loop = asyncio.get_running_loop()
    current = getattr(loop, "_default_executor", None)
    if not isinstance(current, DaemonExecutor):
        loop.set_default_executor(DaemonExecutor())
