"""`uamflight bench log`: what the flight log costs a SITL run, as a ratio measured in one run.

It flies the same seeded mission (20.6 deg roof, seed 3) in five pairs, without and with `--log` (the MCAP
with the raw inputs and the Foxglove scene), alternating so a drifting machine loads both alike.
`overhead_ratio` is the median over the pairs of wall(with log) / wall(without); `*_min`/`*_max` are the
spread, `cpu_overhead_ratio` the same in CPU time (this process and the log's writer process, which runs
on another core). Target (issue #20): <= 1.25 with `log_drops` 0.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from uamflight_sim.inprocess.run import RunOptions, run_sim

TARGET_RATIO = 1.25
PAIRS, QUICK_PAIRS = 5, 1  # five: a 2-core VM drifts by 10-20 % between two missions


def _cpu_s() -> float:
    """This process's CPU time and its reaped children's: the log's writer process is one."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _fly(log_path: Path | None) -> dict[str, Any]:
    t0, c0 = time.perf_counter(), _cpu_s()
    report = run_sim(slope_deg=20.6, seed=3, options=RunOptions(mcap_path=log_path))
    out: dict[str, Any] = {
        "wall_s": time.perf_counter() - t0,
        "cpu_s": _cpu_s() - c0,
        "outcome": report.summary["outcome"],
        "sim_time_s": report.summary["sim_time_s"],
    }
    if log_path is not None:
        from uamflight.telemetry.log import read_log

        contents = read_log(log_path)
        out["records"] = len(contents.messages)
        health = contents.topic("health")  # the writer's own drop count rides on the health stream
        out["log_drops"] = int(health[-1].data["log_drops"]) if health else None
        out["truncated"] = contents.truncated
        out["mb"] = log_path.stat().st_size / 1e6
    return out


def measure(pairs: int) -> dict[str, Any]:
    runs: list[tuple[dict[str, Any], dict[str, Any]]] = []
    with tempfile.TemporaryDirectory(prefix="uam-bench-log-") as tmp:
        for k in range(pairs):
            bare = _fly(None)
            logged = _fly(Path(tmp) / f"flight-{k}.mcap")
            runs.append((bare, logged))
    wall = [b_l[1]["wall_s"] / b_l[0]["wall_s"] for b_l in runs]
    cpu = [b_l[1]["cpu_s"] / b_l[0]["cpu_s"] for b_l in runs]
    last = runs[-1][1]
    ratio = statistics.median(wall)
    return {
        "pairs": pairs,
        "overhead_ratio": ratio,
        "overhead_ratio_min": min(wall),
        "overhead_ratio_max": max(wall),
        "cpu_overhead_ratio": statistics.median(cpu),
        "bare_wall_s": [round(b["wall_s"], 2) for b, _ in runs],
        "logged_wall_s": [round(lg["wall_s"], 2) for _, lg in runs],
        "sim_time_s": last["sim_time_s"],
        "outcomes": sorted({r["outcome"] for pair in runs for r in pair}),
        "log_records": last["records"],
        "log_mb": round(last["mb"], 2),
        "log_truncated": any(lg["truncated"] for _, lg in runs),
        "log_drops": max((lg["log_drops"] or 0) for _, lg in runs),
        "target_ratio": TARGET_RATIO,
        "met": ratio <= TARGET_RATIO and all(lg["log_drops"] == 0 for _, lg in runs),
    }


def run_bench(args: argparse.Namespace) -> int:
    res = measure(QUICK_PAIRS if args.quick else PAIRS)
    if args.json:
        print(json.dumps(res))
    else:
        print(
            f"flight log: {res['overhead_ratio']:.2f}x the wall time of the same run without it "
            f"(median of {res['pairs']}, {res['overhead_ratio_min']:.2f}-{res['overhead_ratio_max']:.2f}; "
            f"CPU {res['cpu_overhead_ratio']:.2f}x), {res['log_records']} records, {res['log_mb']} MB; "
            f"target <= {TARGET_RATIO}x: {'met' if res['met'] else 'NOT met'}"
        )
    return 0 if res["met"] else 1  # as `bench sim`: the exit code says whether the target holds
