"""`uamflight bench log`: the JSON it prints (the ratio itself is a benchmark, not a test threshold)."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from uamflight_sim.inprocess.bench_log import run_bench

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


def test_quick_log_bench_flies_both_and_reports_a_complete_log(capsys: pytest.CaptureFixture[str]) -> None:
    code = run_bench(argparse.Namespace(json=True, quick=True))
    out = json.loads(capsys.readouterr().out)
    assert out["outcomes"] == ["landed"] and out["pairs"] == 1
    for key in ("overhead_ratio", "overhead_ratio_min", "overhead_ratio_max", "cpu_overhead_ratio"):
        assert math.isfinite(out[key]) and out[key] > 0.0, key
    # A whole mission's log: ~1 kHz raw inputs over ~150 s of sim time, complete, nothing dropped.
    assert out["log_records"] > 500 * out["sim_time_s"] and not out["log_truncated"]
    assert out["log_drops"] == 0
    assert code == (0 if out["met"] else 1)
