"""A real, tiny fault campaign in the PyBullet world: the checks, the fault table, the logs, resume (slow)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from uamflight.cli import main
from uamflight_sim.campaign.logcheck import check_log
from uamflight_sim.campaign.results import read_records

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

ROOF = {"roof": {"incline_deg": 20.6, "heading_deg": 90.0, "center_ned_m": [2.0, 0.0, -0.8]}}
ABORT = {"outcome": "aborted", "reason": "servo_lost", "on_ground": True, "action": "abort-and-land"}
# Two sets of faults.yaml made short: 30 % bus timeouts lose a servo within a second, on the pad while the
# level is measured (~1 s of wall time: it never takes off); the dead servo dies at 20 s instead of 60 s
# (~3 s). Both end disarmed on the ground.
SETS = [
    {
        "name": "servo-bus-high",
        "base": ROOF,
        "seed": 12000,
        "set": {"faults.servo_bus.timeout_rate": 0.3},
        "expect": ABORT,
    },
    {
        "name": "dead-servo",
        "base": ROOF,
        "seed": 13000,
        "set": {"faults.servo_bus.dead_servo_id": 13, "faults.servo_bus.dead_at_s": 20.0},
        "expect": ABORT,
    },
]
IDS = ["servo-bus-high-000", "dead-servo-000"]


def _file(tmp_path: Path, sets: list[dict[str, Any]], name: str = "tiny-faults") -> Path:
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump({"name": "tiny-faults", "seed": 3, "sets": sets}))
    return f


def _mtimes(out: Path) -> dict[str, int]:
    return {rid: (out / "runs" / rid / "flight.mcap").stat().st_mtime_ns for rid in IDS}


def test_tiny_fault_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = _file(tmp_path, SETS)
    out = tmp_path / "out"
    cmd = ["campaign", str(f), "--jobs", "2", "--out", str(out)]
    rc = main(cmd)
    printed = capsys.readouterr()
    recs = {r["run_id"]: r for r in read_records(out / "results.jsonl")}
    assert rc == 0, printed.out + printed.err
    assert sorted(recs) == sorted(IDS)
    for rid, r in recs.items():
        assert (r["outcome"], r["reason"], r["disarmed"]) == ("aborted", "servo_lost", True)
        assert r["expect"] == {**ABORT, "max_abs_incline_error_deg": None, "log": "complete"}
        assert r["as_expected"] is True and r["mismatch"] == []
        assert r["crashed"] is False and r["unsafe_ending"] is False
        assert r["log_complete"] is True and r["log_problems"] == []
        assert r["faults"][0].startswith("servo_bus.")
        log = out / "runs" / rid / "flight.mcap"
        chk = check_log(log, r)
        assert chk.complete and chk.messages > (1000 if rid.startswith("dead-servo") else 100)
        assert chk.last_state_t_s == pytest.approx(r["sim_time_s"], abs=0.011)
    assert recs["dead-servo-000"]["sim_time_s"] > 20.0 > recs["servo-bus-high-000"]["sim_time_s"]

    summary = json.loads((out / "summary.json").read_text())
    assert {k: summary[k] for k in ("runs", "outcome_as_expected", "crashes", "unsafe_endings")} == {
        "runs": 2,
        "outcome_as_expected": 2,
        "crashes": 0,
        "unsafe_endings": 0,
    }
    assert summary["logs_incomplete"] == 0 and summary["logs_checked"] == 2
    assert summary["landed"] == 0 and summary["mean_abs_error_deg"] is None  # the paper's keys stay
    assert [s["set"] for s in summary["fault_sets"]] == ["servo-bus-high", "dead-servo"]
    assert summary["fault_sets"][1]["faults"] == ["servo_bus.dead_servo_id", "servo_bus.dead_at_s"]
    assert summary["not_as_expected"] == []

    table = (out / "table.md").read_text()
    assert table in printed.out
    assert (
        "| servo-bus-high | servo_bus.timeout_rate | aborted/servo_lost; abort-and-land | 1 | 1/1 | 0 | 0 "
        "| 0 | aborted/servo_lost ×1 |"
    ) in table
    assert "| dead-servo | servo_bus.dead_servo_id, servo_bus.dead_at_s | aborted/servo_lost;" in table
    assert "| **Total** | | | 2 | 2/2 | 0 | 0 | 0 | aborted/servo_lost ×2 |" in table
    assert (
        "fault runs 2: outcome as expected 2, crashes 0, unsafe endings 0, logs incomplete 0" in printed.out
    )

    # --resume with everything finished: nothing flies, nothing is rewritten.
    lines, mtimes = (out / "results.jsonl").read_text(), _mtimes(out)
    assert main([*cmd, "--resume"]) == 0
    assert "2 already finished, 0 to fly" in capsys.readouterr().err
    assert (out / "results.jsonl").read_text() == lines and _mtimes(out) == mtimes

    # A stricter file: the finished runs are re-checked against it, not flown again (expect is not flown).
    wrong = [SETS[0] | {"expect": {"outcome": "landed", "action": "continue"}}, SETS[1]]
    assert main(["campaign", str(_file(tmp_path, wrong, "stricter")), "--out", str(out), "--resume"]) == 1
    err = capsys.readouterr()
    assert "2 already finished, 0 to fly" in err.err
    assert "| servo-bus-high | servo_bus.timeout_rate | landed; continue | 1 | 0/1 |" in err.out
    assert (
        "- servo-bus-high-000: outcome 'aborted', expected 'landed'; reason 'servo_lost', expected ''"
        in err.out
    )
    assert (out / "results.jsonl").read_text() == lines and _mtimes(out) == mtimes

    # One run unfinished (its record gone): --resume flies that one only.
    kept = [x for x in lines.splitlines() if json.loads(x)["run_id"] == "dead-servo-000"]
    (out / "results.jsonl").write_text(kept[0] + "\n")
    assert main([*cmd, "--resume"]) == 0
    assert "1 already finished, 1 to fly" in capsys.readouterr().err
    after = (out / "results.jsonl").read_text().splitlines()
    assert after[0] == kept[0] and json.loads(after[1])["run_id"] == "servo-bus-high-000"
    new = _mtimes(out)
    assert new["dead-servo-000"] == mtimes["dead-servo-000"] and new["servo-bus-high-000"] > mtimes[IDS[0]]
    assert json.loads(after[1])["log_complete"] is True
