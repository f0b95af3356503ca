"""Free a MAVSDK instance (or plugin) only when no call is inside it.

A plugin call that lost its autopilot (`action.land()` with the link down) stays inside MAVSDK in an
executor worker until MAVSDK's own timeout, long after the awaiting coroutine gave up on its
`asyncio.timeout`. `Mavsdk.destroy()` under that call frees the plugin the C++ code is still using: a
segfault (seen once in CI: the link-loss mission's close, with a worker inside `land()`). So the flight's
close hands the instance here: destroyed at once when the loop's executor has no call in flight, else by a
releaser thread once the calls have ended. A call stuck for longer than `RELEASE_WAIT_S` leaves the
instance alive for the rest of the process (its memory and threads are the process's to free) rather
than risk the crash. Plugins made for one read (Param, Info in autopilot_info.py) are released the same way.

One destroy at a time, in this module. The wrapper's destroy() is idempotent but does not wait: a second
caller finds the handle taken and returns while the first is still inside the C call. A Param released
by one releaser thread and its Mavsdk by another (both wake when the last call ends) then reach
mavsdk_destroy with the plugin half freed, and libcmavsdk aborts ("System(s) still referenced by a
plugin"). The flight hands its System and plugins in with the instance (`Together`): freed in order, in
one thread, and pinned until then, so no thread that drops a last reference (a worker, the GC) frees one
beside mavsdk_destroy.

mavsdk's own atexit hook destroys every live instance at exit. This module registers its hook after
importing mavsdk, so (atexit runs hooks last-in first-out) it runs first: it gives pending releases up to
`EXIT_WAIT_S`, and takes an instance still in use out of mavsdk's set of live instances and pins it, so
neither that hook nor the interpreter's teardown frees it under the call.
"""

from __future__ import annotations

import atexit
import ctypes
import logging
import threading
import time
from typing import Protocol

import mavsdk.mavsdk as _mavsdk_core

from uamflight.backends.mavsdk.executor import DaemonExecutor

log = logging.getLogger(__name__)

#: How long a releaser thread waits for the calls in flight (MAVSDK's command retries end well within it).
RELEASE_WAIT_S = 60.0
#: At interpreter exit, how long pending releases may still wait for their calls, all together.
EXIT_WAIT_S = 3.0


class Destroyable(Protocol):
    def destroy(self) -> None: ...


_lock = threading.Lock()
_destroying = threading.RLock()  # held for a whole destroy(): never two beside each other (module doc)
_pending: dict[int, tuple[Destroyable, DaemonExecutor]] = {}  # id -> instance waiting for its calls to end


class Together:
    """Destroyables freed in this order in one destroy(): a System's plugins, the System, its Mavsdk."""

    def __init__(self, *parts: Destroyable) -> None:
        self.parts = parts

    def destroy(self) -> None:
        for part in self.parts:
            part.destroy()


def release(instance: Destroyable, executor: DaemonExecutor | None) -> bool:
    """Destroy `instance` now if no call is in flight, else once they end. True if destroyed now.

    `executor` is the loop's (install_on_running_loop); None, or another kind, means no call can be inside.
    """
    if not isinstance(executor, DaemonExecutor) or executor.in_flight == 0:
        _destroy(instance)
        return True
    key = id(instance)
    with _lock:
        _pending[key] = (instance, executor)
    log.info("MAVSDK instance to be freed once its %d call(s) in flight end", executor.in_flight)
    threading.Thread(target=_release_later, args=(key,), name="mavsdk-release", daemon=True).start()
    return False


def pending() -> int:
    """Instances waiting for their calls to end (for tests and the soak's leak checks)."""
    with _lock:
        return len(_pending)


def _release_later(key: int) -> None:
    with _lock:
        entry = _pending.get(key)
    if entry is None:
        return
    instance, executor = entry
    if not executor.wait_settled(RELEASE_WAIT_S):
        # Left pending: the exit hook pins it. Its memory and io thread are the process's from here on.
        log.warning("a MAVSDK call is still running after %.0f s: its instance is not freed", RELEASE_WAIT_S)
        return
    with _lock:
        if _pending.pop(key, None) is None:
            return  # the exit hook took it
    _destroy(instance)


def _destroy(instance: Destroyable, timeout_s: float = -1) -> bool:
    if not _destroying.acquire(timeout=timeout_s):
        return False
    try:
        instance.destroy()
    except RuntimeError:
        # The C++ instance is freed first; then the wrapper ends first_autopilot() waits on their loop,
        # which a late release may find closed: nothing is waiting there any more.
        log.debug("MAVSDK instance freed after its event loop closed")
    finally:
        _destroying.release()
    return True


def _settle_at_exit() -> None:
    deadline = time.monotonic() + EXIT_WAIT_S
    with _lock:
        entries = list(_pending.items())
        _pending.clear()
    for _key, (instance, executor) in entries:
        if executor.wait_settled(max(0.0, deadline - time.monotonic())) and _destroy(
            instance, max(0.0, deadline - time.monotonic())
        ):
            continue
        # Still inside a call: out of mavsdk's exit hook's reach, and one reference that is never dropped
        # (so no __del__ during the interpreter's teardown). The process's exit frees it.
        parts = instance.parts if isinstance(instance, Together) else (instance,)
        for part in parts:
            for obj in (part, getattr(part, "_mavsdk", None)):  # the asyncio wrapper and its core
                if obj is not None:
                    _mavsdk_core._live_instances.discard(obj)
                    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


atexit.register(_settle_at_exit)
