"""A host-stall meter: `python -m uamflight_sim.wire.hiccup`, beside a flight, until SIGTERM.

It sleeps 1 ms at a time and records every oversleep above `STALL_S`: a whole-host pause (a virtual
machine's vCPU descheduled, the kernel reclaiming memory) stalls this process too, so a gyro gap that
ends with one of these stalls is the host's, not the app's. On SIGTERM it prints one JSON line:
the longest oversleep [ms], how many passed 10 and 20 ms, and the worst ten as (monotonic end time [s],
length [ms]); CLOCK_MONOTONIC is the app's clock too, so the times compare with its log.
"""

from __future__ import annotations

import json
import signal
import sys
import time

TICK_S = 0.001
STALL_S = 0.005


def main() -> int:
    stop = False

    def on_term(_sig: int, _frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    stalls: list[tuple[float, float]] = []
    longest = 0.0
    last = time.monotonic()
    while not stop:
        time.sleep(TICK_S)
        now = time.monotonic()
        over = now - last - TICK_S
        longest = max(longest, over)
        if over > STALL_S:
            stalls.append((now, over))
        last = now
    worst = sorted(stalls, key=lambda s: -s[1])[:10]
    print(
        json.dumps(
            {
                "stall_max_ms": round(1e3 * longest, 1),
                "stalls_over_10ms": sum(1 for _, s in stalls if s > 0.010),
                "stalls_over_20ms": sum(1 for _, s in stalls if s > 0.020),
                "worst": [(round(t, 3), round(1e3 * s, 1)) for t, s in worst],
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
