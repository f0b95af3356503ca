"""Per-run and campaign figures from synthetic data, and `uamflight plot` errors (fast)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from uamflight.cli import main

pytest.importorskip("matplotlib")


def _write_run(d: Path) -> None:
    t = [0.02 * i for i in range(500)]
    tau = [[0.3 * math.sin(x), 0.05, 0.0] for x in t]
    summary = {
        "scenario": "synthetic",
        "landed": True,
        "true_incline_deg": 20.0,
        "estimated_incline_deg": 19.8,
        "phases": [
            {"name": "approach", "start_s": 0.0, "end_s": 3.0},
            {"name": "probe", "start_s": 3.0, "end_s": 8.0},
        ],
        "contacts": [{"arm": "left", "t_s": 5.0, "point_world_m": [2.0, -0.3, -0.9]}],
    }
    n = [0.0, math.sin(math.radians(20)), -math.cos(math.radians(20))]
    trace = {
        "observer": {"t_s": t, "tau_nm": tau, "armed": [True] * len(t)},
        "threshold_nm": 0.4,
        "detector_axes": ["x"],
        "path": {"t_s": t, "pos_ned_m": [[2.0, 0.0, -1.5 + 0.001 * i] for i in range(len(t))]},
        "true_roof": {"present": True, "normal_ned": n, "point_ned_m": [2.0, 0.0, -0.8]},
        "estimated_plane": {"normal": n, "centroid_ned_m": [2.0, 0.0, -0.81], "incline_deg": 19.8},
    }
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps(summary))
    (d / "trace.json").write_text(json.dumps(trace))


def test_plot_command_writes_both_figures(tmp_path: Path) -> None:
    _write_run(tmp_path / "run")
    assert main(["plot", str(tmp_path / "run"), "--out", str(tmp_path / "fig")]) == 0
    for name in ("torque_time.png", "path_yz.png"):
        png = (tmp_path / "fig" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_plot_command_bad_run_dir_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plot", str(tmp_path / "nope")]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["plot", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "summary.json: missing" in err and "Traceback" not in err


def test_campaign_figures(tmp_path: Path) -> None:
    from uamflight_sim.campaign.plots import campaign_figures

    recs = [
        {
            "set": s,
            "run_id": f"{s}-{i}",
            "true_incline_deg": v,
            "estimated_incline_deg": v + 0.1 * i,
            "incline_error_deg": -0.1 * i,
            "true_roof_heading_deg": 90.0,
            "landed": i != 2,
        }
        for s, v in (("11.3", 11.3), ("20.6", 20.6))
        for i in range(3)
    ]
    figs = campaign_figures(recs, tmp_path)
    assert [p.name for p in figs] == ["incline_scatter.png", "error.png"]  # no contacts: no sensing figure
    for p in figs:
        assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 20_000
    touch = [
        {"method": m, "detection_latency_s": 0.1 * (k + 1), "force_at_detection_n": 0.2 * k}
        for k, m in enumerate(["load", "load", "torque", "blocked"])
    ]
    recs[0]["contacts"] = [*touch, {"method": "torque", "detection_latency_s": None}]  # and a false one
    figs = campaign_figures(recs, tmp_path)
    assert figs[-1].name == "sensing.png" and figs[-1].stat().st_size > 20_000
