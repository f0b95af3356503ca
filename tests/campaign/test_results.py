"""Summary statistics, the paper's table and resume planning on synthetic results (fast)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from uamflight.errors import ConfigError
from uamflight_sim.campaign.results import ordered, parse_table_errors, read_records, summarize, table_md
from uamflight_sim.campaign.runner import RESULTS_FILE, plan, record_for
from uamflight_sim.campaign.spec import Campaign, expand


def _rec(set_name: str, i: int, err: float | None, landed: bool = True, **kw: Any) -> dict[str, Any]:
    true = {"11.3": 11.3, "20.6": 20.6}.get(set_name, 5.0)
    return {
        "run_id": f"{set_name}-{i:03d}",
        "set": set_name,
        "landed": landed,
        "outcome": "landed" if landed else "aborted",
        "reason": "" if landed else "no_contact",
        "message": "",
        "true_incline_deg": true,
        "estimated_incline_deg": None if err is None else true - err,
        "incline_error_deg": err,
        "heading_error_deg": None,
        "false_contacts": 0,
        "wall_time_s": 8.0,
        **kw,
    }


RECORDS = [
    _rec("11.3", 0, 0.5),
    _rec("11.3", 1, -0.25),
    _rec("11.3", 2, 0.1),
    _rec("20.6", 0, -1.0, false_contacts=2),
    _rec("20.6", 1, None, landed=False),
    _rec("20.6", 2, 0.3, landed=False),
]


def test_summary_statistics() -> None:
    s = summarize(RECORDS, "t", planned=7)
    assert s["runs"] == 6 and s["planned_runs"] == 7 and s["landed"] == 4
    assert s["landing_rate"] == pytest.approx(4 / 6)
    assert s["estimates"] == 5
    assert s["mean_abs_error_deg"] == pytest.approx((0.5 + 0.25 + 0.1 + 1.0 + 0.3) / 5)
    assert s["max_abs_error_deg"] == 1.0
    assert s["false_contacts"] == 2 and s["false_contact_runs"] == ["20.6-000"]
    assert s["sets"]["11.3"]["mean_abs_error_deg"] == pytest.approx(0.85 / 3)
    assert s["sets"]["20.6"]["landed"] == 1
    assert [m["run_id"] for m in s["not_landed"]] == ["20.6-001", "20.6-002"]


def test_paper_table_matches_the_records() -> None:
    text = table_md(RECORDS, "t")
    assert "| Set | Exp. 1 | Exp. 2 | Exp. 3 | Set avg. abs. |" in text
    assert parse_table_errors(text) == {"11.3": [0.5, -0.25, 0.1], "20.6": [-1.0, None, 0.3]}
    assert "| 11.3 | 0.50° | -0.25° | 0.10° | 0.28° |" in text
    assert "**Total** | 0.43° |" in text
    assert "n/a (no_contact)" in text and "0.30° ✗" in text  # failures are visible, not dropped
    assert "Landings: 4/6" in text


def test_wide_sets_get_one_row_per_run() -> None:
    recs = [_rec("random", i, 0.01 * i) for i in range(12)]
    text = table_md(recs, "r")
    assert text.count("| random | random-") == 12
    assert "| **Total** | 12 | 0.06° | 0.11° | 12/12 |" in text


def test_ordered_follows_the_campaign_not_the_finish_order() -> None:
    shuffled = [RECORDS[4], RECORDS[0], RECORDS[2], RECORDS[1]]
    order = [r["run_id"] for r in RECORDS]
    assert [r["run_id"] for r in ordered(shuffled, order)] == ["11.3-000", "11.3-001", "11.3-002", "20.6-001"]


def _specs() -> list[Any]:
    c = Campaign.model_validate({"sets": [{"name": "a", "runs": 3, "base": {"max_sim_time_s": 5.0}}]})
    return expand(c)


def test_resume_plans_only_unfinished_runs_and_ignores_a_torn_line(tmp_path: Path) -> None:
    specs = _specs()
    with (tmp_path / RESULTS_FILE).open("w") as f:
        f.write(json.dumps(record_for(specs[1], {"landed": True})) + "\n")
        f.write('{"run_id": "a-000", "set": "a", "lan')  # killed mid-write: that run never finished
    assert [r["run_id"] for r in read_records(tmp_path / RESULTS_FILE)] == ["a-001"]
    p = plan(specs, tmp_path, resume=True)
    assert [s.run_id for s in p.todo] == ["a-000", "a-002"]
    assert [r["run_id"] for r in p.done] == ["a-001"]
    with pytest.raises(ConfigError, match="--resume"):
        plan(specs, tmp_path, resume=False)


def test_resume_refuses_results_of_a_different_campaign(tmp_path: Path) -> None:
    specs = _specs()
    other = Campaign.model_validate({"sets": [{"name": "a", "runs": 1, "base": {"max_sim_time_s": 6.0}}]})
    (tmp_path / RESULTS_FILE).write_text(json.dumps(record_for(expand(other)[0], {"landed": True})) + "\n")
    with pytest.raises(ConfigError, match="different campaign file"):
        plan(specs, tmp_path, resume=True)


def test_the_table_counts_how_often_the_true_incline_is_inside_the_interval() -> None:
    recs = [{**r, "incline_ci95_deg": 0.4} for r in RECORDS]  # errors 0.5, 0.25, 0.1, 1.0, 0.3 (abs)
    s = summarize(recs, "t", planned=6)
    assert (s["ci95_runs"], s["ci95_covered"]) == (5, 3)
    assert s["mean_incline_ci95_deg"] == pytest.approx(0.4)
    assert "True incline within the 95 % interval: 3/5 (mean half-width 0.40°)." in table_md(recs, "t")
    assert "95 % interval" not in table_md(RECORDS, "t")  # runs from before the interval: no line


def _contact(method: str, latency: float | None, force: float | None) -> dict[str, Any]:
    return {"method": method, "detection_latency_s": latency, "force_at_detection_n": force}


def test_sensing_statistics_and_table_per_channel() -> None:
    recs = [
        _rec(
            "a",
            0,
            0.1,
            flight_time_s=150.0,
            contacts=[_contact("load", 0.2, 0.4), _contact("torque", 0.5, 1.0)],
        ),
        _rec(
            "a",
            1,
            0.2,
            flight_time_s=130.0,
            contacts=[_contact("load", 0.3, 0.6), _contact("load", 0.1, None)],
        ),
        # a false contact (no true touch) counts in neither the latencies nor the forces
        _rec("a", 2, 0.2, flight_time_s=140.0, contacts=[_contact("torque", None, None)]),
    ]
    st = summarize(recs, "s")["sensing"]
    assert st["contacts"] == 4
    assert st["median_latency_s"] == pytest.approx(0.25)
    assert st["median_force_at_detection_n"] == pytest.approx(0.6) and st["max_force_at_detection_n"] == 1.0
    assert st["median_flight_time_s"] == 140.0
    assert st["channels"]["load"]["contacts"] == 3 and st["channels"]["load"]["median_latency_s"] == 0.2
    assert st["channels"]["torque"]["median_latency_s"] == 0.5 and st["channels"]["blocked"]["contacts"] == 0
    text = table_md(recs, "s")
    assert "| a-000 | 1/1/0 | 0.35 s | 0.70 N | 150.0 s |" in text
    assert "| a-002 | 0/0/0 | n/a | n/a | 140.0 s |" in text
    assert "| load | 3 | 0.20 s |" in text
    assert "Median flight time (take-off to disarmed): 140.0 s." in text
    # The paper's table is still parsed from the same file: the sensing table does not confuse it.
    assert parse_table_errors(text) == {"a": [0.1, 0.2, 0.2]}
    assert "Sensing" not in table_md(RECORDS, "t")  # no contacts recorded: no sensing table
