"""A soak of the drone's code path: `python -m uamflight_sim.wire.soak --minutes 120` (issue #21).

One wire-level mission (`uamflight sim --wire`: MAVSDK, the Feetech driver, telemetry and the flight log
on) that probes the roof, plans, and then hovers at the operator's gate (`require_confirmation`) for
`--minutes`, every stream running: the 250 Hz gyro, the 100 Hz servo bus, setpoints, telemetry, the log.
When the gate times out the mission flies home and lands (its own rule). A sampler in the app's loop
records resident memory, open file descriptors, threads and asyncio tasks every `--sample-s`; the
verdict compares the last sample with the one at `--settle-min` (the issue's bound: <= 10 MB growth,
tasks and descriptors stable). One JSON object on stdout; a progress line per sample on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from uamflight_sim.wire.companion import Sample, Watch

MAX_GROWTH_MB = 10.0
#: sim time beyond the hover for the flight itself: take-off, probing, plan, the way home [s]
FLIGHT_MARGIN_S = 900.0


def soak_sim_time_s(minutes: float) -> float:
    """The world's lifetime for a soak hovering `minutes` at the gate (it must outlive the mission)."""
    return minutes * 60.0 + FLIGHT_MARGIN_S


def verdict(samples: list[Sample], settle_s: float) -> dict[str, object]:
    """Growth from the first sample at or after `settle_s` to the last one."""
    later = [s for s in samples if s.t_s >= settle_s]
    if len(later) < 2:
        return {"judged": False, "why": f"fewer than 2 samples after {settle_s:.0f} s"}
    a, b = later[0], later[-1]
    growth = b.rss_mb - a.rss_mb
    return {
        "judged": True,
        "from_s": a.t_s,
        "to_s": b.t_s,
        "rss_growth_mb": round(growth, 2),
        "fds": [a.fds, b.fds, max(s.fds for s in later)],
        "threads": [a.threads, b.threads, max(s.threads for s in later)],
        "tasks": [a.tasks, b.tasks, max(s.tasks for s in later)],
        "met": growth <= MAX_GROWTH_MB and b.fds <= a.fds and b.tasks <= a.tasks and b.threads <= a.threads,
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m uamflight_sim.wire.soak", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--minutes", type=float, default=120.0, help="hover at the gate this long [min]")
    ap.add_argument("--sample-s", type=float, default=30.0, help="sampling period [s]")
    ap.add_argument("--settle-min", type=float, default=10.0, help="growth is measured from here [min]")
    ap.add_argument(
        "--log-dir", type=Path, default=None, help="keep the flight log here (default: a temp dir)"
    )
    args = ap.parse_args(argv)
    if not 0.5 <= args.minutes <= 240.0 or not 1.0 <= args.sample_s <= 600.0:
        print("soak: --minutes must be within 0.5..240 and --sample-s within 1..600", file=sys.stderr)
        return 2
    import tempfile

    from uamflight.config import TelemetryConfig
    from uamflight_sim.inprocess.run import RunOptions
    from uamflight_sim.scenario import Scenario
    from uamflight_sim.wire.process import free_tcp_port
    from uamflight_sim.wire.run import run_wire

    def progress(s: Sample) -> None:
        print(
            f"soak {s.t_s / 60:6.1f} min  rss {s.rss_mb:6.1f} MB  fds {s.fds}  threads {s.threads}  "
            f"tasks {s.tasks}",
            file=sys.stderr,
            flush=True,
        )

    samples: list[Sample] = []
    watch = Watch(args.sample_s, samples, progress)
    with tempfile.TemporaryDirectory(prefix="uamflight-soak-") as tmp:
        log_dir = args.log_dir or Path(tmp)
        log_dir.mkdir(parents=True, exist_ok=True)
        telemetry = TelemetryConfig(enabled=True, listen=(f"tcp/127.0.0.1:{free_tcp_port()}",))
        rep = run_wire(
            # The world ends at its scenario's max_sim_time_s (600 s by default): the first 2-hour soak
            # lost its world after 10 minutes, the app then saw its servo port and its autopilot gone.
            scenario=Scenario.from_slope(20.6, 90.0, max_sim_time_s=soak_sim_time_s(args.minutes)),
            max_wall_s=args.minutes * 60.0 + 900.0,
            options=RunOptions(telemetry=telemetry, mcap_path=log_dir / "soak.mcap"),
            mission_overrides={"require_confirmation": True, "timeouts.confirmation_s": args.minutes * 60.0},
            watch=watch,
        )
    s = rep.summary
    out = {
        "minutes": args.minutes,
        "outcome": s["outcome"],
        "reason": s["reason"],
        "disarmed": s.get("disarmed"),
        "flight_log": s.get("flight_log"),
        "wire": s.get("wire"),  # the link's counters and the world's servo-bus timing
        "verdict": verdict(samples, args.settle_min * 60.0),
        "samples": [asdict(x) for x in samples],
    }
    print(json.dumps(out, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
