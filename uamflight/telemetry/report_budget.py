"""How often a repeated refusal is reported: a token bucket over the vehicle's time.

A ground station (or anyone on the drone's network) can send thousands of refused commands a second.
Each is counted (`TelemetryStats.commands_refused`, in the health stream), but logging and publishing
each one would flood the journal and the telemetry's reliable event queue, which is drained before the
streams: the ground would stop seeing the vehicle's state. So a burst of reports goes out, then one a
second of the vehicle's time, each saying how many were not reported since the last.
"""

from __future__ import annotations

import threading


class ReportBudget:
    """`allow(now_s)` -> (report this one?, refusals not reported since the last report)."""

    def __init__(self, burst: int = 5, per_s: float = 1.0) -> None:
        self._burst = float(burst)
        self._per_s = per_s
        self._tokens = float(burst)
        self._last_s: float | None = None
        self._withheld = 0
        self._lock = threading.Lock()  # Zenoh may call its queryable from more than one thread

    def allow(self, now_s: float) -> tuple[bool, int]:
        with self._lock:
            if self._last_s is not None:
                elapsed_s = max(0.0, now_s - self._last_s)  # a new flight's clock starts over
                self._tokens = min(self._burst, self._tokens + elapsed_s * self._per_s)
            self._last_s = now_s
            if self._tokens < 1.0:
                self._withheld += 1
                return False, 0
            self._tokens -= 1.0
            withheld, self._withheld = self._withheld, 0
            return True, withheld
