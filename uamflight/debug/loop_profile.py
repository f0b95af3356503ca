"""Where the asyncio loop's CPU goes, by component: the hidden `uamflight run --debug-loop-profile PATH`.

Every callback the loop runs (`asyncio.events.Handle._run`: task steps and plain callbacks alike) is
timed on the loop thread's CPU clock (`time.thread_time`: a callback preempted by another process is
not charged for it) and charged to a component by its task's name or its callback's qualified name
(COMPONENTS). What the callbacks do not account for is the loop itself: epoll and its own bookkeeping.
Written as JSON when the run ends. Only on asyncio's own loop (uvloop runs its handles in C). The timing
costs two clock reads and a lookup a callback, a few percent of the app's CPU; `uamflight bench app`
flies it on its bare flight only.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uamflight.clock import wall_time_s

#: component -> the prefixes of the task names and callback qualnames that are its (first match wins)
COMPONENTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("servo bus", ("arms.", "FeetechBus.")),
    (
        "autopilot link",  # the app's own MAVLink split and decode, MAVSDK's callbacks, setpoints, link watch
        (
            "mavsdk.",
            "flight.",
            "preflight.",
            "SampleSplitter.",
            "SerialSampleSplitter.",
            "Inbox.",
            "_chain_future",
        ),
    ),
    ("pipeline", ("pipeline.",)),
    ("mission", ("mission", "guidance.")),
    ("telemetry and log", ("telemetry.",)),
)
OTHER = "other callbacks (timers' futures, thread wake-ups)"
LOOP_ITSELF = "the loop itself (epoll, scheduling)"
_TOP_CALLBACKS = 25


def _key(callback: Any) -> str:
    owner = getattr(callback, "__self__", None)
    if isinstance(owner, asyncio.Task):
        return owner.get_name()
    f = getattr(callback, "__func__", callback)
    return str(getattr(f, "__qualname__", type(f).__name__))


def component_of(key: str) -> str:
    for name, prefixes in COMPONENTS:
        if key.startswith(prefixes):
            return name
    return OTHER


class LoopProfile:
    """Installed on asyncio's Handle class for one run (`install`, then `uninstall` and `report`)."""

    def __init__(self) -> None:
        self.stats: dict[str, list[float]] = {}  # key -> [calls, cpu_s]
        self._original: Callable[[asyncio.Handle], None] | None = None
        self._t0_wall = self._t0_cpu = 0.0
        self._t1_wall = self._t1_cpu = 0.0

    def install(self) -> None:
        """Call from the loop's thread before the loop starts (its CPU clock is the one read)."""
        original = asyncio.Handle._run
        stats, cpu, key_of = self.stats, time.thread_time, _key

        def _run(self: asyncio.Handle) -> None:
            t0 = cpu()
            try:
                original(self)
            finally:
                k = key_of(self._callback)  # type: ignore[attr-defined]
                s = stats.get(k)
                if s is None:
                    stats[k] = s = [0, 0.0]
                s[0] += 1
                s[1] += cpu() - t0

        self._original = original
        asyncio.Handle._run = _run  # type: ignore[method-assign]
        self._t0_wall, self._t0_cpu = wall_time_s(), time.thread_time()

    def uninstall(self) -> None:
        if self._original is not None:
            asyncio.Handle._run = self._original  # type: ignore[method-assign, assignment]
            self._original = None
        self._t1_wall, self._t1_cpu = wall_time_s(), time.thread_time()

    def report(self) -> dict[str, Any]:
        loop_cpu = self._t1_cpu - self._t0_cpu
        by_component: dict[str, dict[str, float]] = {}
        for key, (calls, cpu_s) in self.stats.items():
            c = by_component.setdefault(component_of(key), {"cpu_s": 0.0, "calls": 0})
            c["cpu_s"] += cpu_s
            c["calls"] += calls
        in_callbacks = sum(c["cpu_s"] for c in by_component.values())
        by_component[LOOP_ITSELF] = {"cpu_s": max(0.0, loop_cpu - in_callbacks), "calls": 0}
        for c in by_component.values():
            c["share"] = c["cpu_s"] / loop_cpu if loop_cpu > 0 else 0.0
        top = sorted(self.stats.items(), key=lambda kv: -kv[1][1])[:_TOP_CALLBACKS]
        return {
            "wall_s": self._t1_wall - self._t0_wall,
            "loop_thread_cpu_s": loop_cpu,
            "components": dict(sorted(by_component.items(), key=lambda kv: -kv[1]["cpu_s"])),
            "callbacks": {
                k: {"calls": int(n), "cpu_s": t, "component": component_of(k)} for k, (n, t) in top
            },
        }

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(self.report(), indent=1))
