"""`uamflight bench sim`: the JSON it prints (the numbers themselves are benchmarks, not test thresholds)."""

from __future__ import annotations

import argparse
import json

import pytest

from uamflight_sim.inprocess.bench import _median_of, run_bench


def test_median_and_spread_of_repeated_runs() -> None:
    runs = [{"rtf_hover": 31.0}, {"rtf_hover": 12.0}, {"rtf_hover": 29.0}]
    assert _median_of(runs, "rtf_hover") == {"rtf_hover": 29.0, "rtf_hover_min": 12.0, "rtf_hover_max": 31.0}


@pytest.mark.sitl
def test_quick_bench_prints_every_key(capsys: pytest.CaptureFixture[str]) -> None:
    code = run_bench(argparse.Namespace(json=True, quick=True))
    out = json.loads(capsys.readouterr().out)
    for key in ("rtf_hover", "rtf_roof", "cpu_rtf_hover", "cpu_rtf_roof", "rtf_hover_min", "rtf_roof_max"):
        assert out[key] > 0.0
    assert out["roof_contacts"] >= 3  # it really rests on the roof: legs and end-effectors
    assert code == (0 if out["meets_targets"] else 1)
