"""Real mini-campaigns in the PyBullet world: table vs results, Ctrl-C and --resume, a Dask cluster (slow)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from uamflight.cli import main
from uamflight_sim.campaign.results import parse_table_errors, read_records

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


def _campaign_file(tmp_path: Path, runs: int, base: object, name: str = "mini") -> Path:
    f = tmp_path / f"{name}.yaml"
    sets = [
        {
            "name": "s20",
            "base": base,
            "runs": runs,
            "seed": 5,
            "random": {"mismatch.thrust_scale": {"uniform": [0.95, 1.05]}},
        }
    ]
    f.write_text(yaml.safe_dump({"name": name, "seed": 1, "sets": sets}))
    return f


# A run cut at 30 s of sim time (still approaching): ~3 s of wall time, enough to interrupt between runs.
SHORT = {"roof": {"incline_deg": 20.6}, "max_sim_time_s": 30.0}


def test_mini_campaign_table_matches_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = _campaign_file(tmp_path, 2, "paper-20.6")
    out = tmp_path / "out"
    rc = main(["campaign", str(f), "--jobs", "1", "--out", str(out), "--figures-per-run"])
    recs = read_records(out / "results.jsonl")
    assert rc == 0, recs
    assert [r["run_id"] for r in recs] == ["s20-000", "s20-001"]
    assert all(r["landed"] and r["set"] == "s20" and r["params"]["incline_deg"] == 20.6 for r in recs)
    # The README's paper-campaign claim: <= 0.5 deg with +-5 % thrust mismatch (measured max 0.18 over 9
    # runs). These two runs are deterministic (seeded draws); 0.5 is the claim itself, about 3x the
    # measured worst, and a wrong plane (~17 deg) or a mismatch the observer cannot absorb fails it.
    assert all(abs(r["incline_error_deg"]) <= 0.5 for r in recs), [r["incline_error_deg"] for r in recs]
    table = (out / "table.md").read_text()
    assert parse_table_errors(table) == {"s20": [round(r["incline_error_deg"], 2) for r in recs]}
    assert table in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["landed"] == 2 and summary["landing_rate"] == 1.0
    mean = sum(abs(r["incline_error_deg"]) for r in recs) / 2
    assert summary["mean_abs_error_deg"] == pytest.approx(mean)
    assert summary["false_contacts"] == sum(r["false_contacts"] for r in recs)
    for rid in ("s20-000", "s20-001"):
        d = out / "runs" / rid
        for name in ("summary.json", "trace.json", "scenario.json", "torque_time.png", "path_yz.png"):
            assert (d / name).stat().st_size > 0, d / name
        assert not (d / "flight.mcap").exists()  # no expect: no flight log, as before
    assert all(r["expect"] is None and r["as_expected"] is None and r["log_complete"] is None for r in recs)
    assert "## Faults" not in table and summary["fault_sets"] == [] and summary["logs_checked"] == 0
    assert (out / "incline_scatter.png").stat().st_size > 20_000


def test_ctrl_c_keeps_finished_runs_and_resume_reruns_none_of_them(tmp_path: Path) -> None:
    f = _campaign_file(tmp_path, 3, SHORT)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "uamflight.cli", "campaign", str(f), "--jobs", "1", "--out", str(out)]
    # Ctrl-C as from a terminal: a job started in the background without job control (`cmd &` in a
    # script, as a CI runner may start the suite) inherits SIGINT ignored, and Python then installs no
    # KeyboardInterrupt at all: the campaign would not see the interrupt this test sends. A handled
    # signal is reset to its default by exec, so the campaign starts as from a terminal.
    ours = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, ours)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 60.0
    while not (results.exists() and results.read_text().count("\n") >= 1) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    kept = results.read_text().splitlines()
    assert 1 <= len(kept) < 3, "the interrupt came after the last run: this test proved nothing"

    rc = subprocess.run([*cmd, "--resume"], check=False, capture_output=True, text=True, timeout=120)
    assert f"{len(kept)} already finished, {3 - len(kept)} to fly" in rc.stderr
    lines = results.read_text().splitlines()
    assert lines[: len(kept)] == kept  # the finished runs are untouched, not flown again
    assert sorted(json.loads(x)["run_id"] for x in lines) == ["s20-000", "s20-001", "s20-002"]
    assert all(json.loads(x)["reason"] == "sim_time_exceeded" for x in lines)  # what SHORT runs end with

    again = subprocess.run([*cmd, "--resume"], check=False, capture_output=True, text=True, timeout=60)
    assert "3 already finished, 0 to fly" in again.stderr
    assert results.read_text().splitlines() == lines
    refused = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and "--resume" in refused.stderr


def test_dask_local_cluster(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed", reason="Dask not installed (extra `cluster`)")
    f = _campaign_file(tmp_path, 1, {**SHORT, "max_sim_time_s": 10.0})
    out = tmp_path / "out"
    with distributed.LocalCluster(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        rc = main(["campaign", str(f), "--out", str(out), "--scheduler", cluster.scheduler_address])
    (rec,) = read_records(out / "results.jsonl")
    assert rc == 1  # cut at 10 s: not landed, by design of this short run
    assert rec["run_id"] == "s20-000" and rec["reason"] == "sim_time_exceeded"
    assert rec["sim_time_s"] == pytest.approx(10.0, abs=0.1)
    assert (out / "runs" / "s20-000" / "trace.json").exists()


def test_unreachable_scheduler_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("distributed", reason="Dask not installed (extra `cluster`)")
    from uamflight_sim.campaign import runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1.0)
    f = _campaign_file(tmp_path, 1, SHORT)
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err
    assert "Dask scheduler" in err and "Traceback" not in err
