"""Fault sets: `expect:` in the campaign file, the checks on synthetic summaries, the fault table, the exit
code (fast: no simulation)."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from uamflight.cli import main
from uamflight.errors import ConfigError
from uamflight_sim.campaign.expect import assess, counts, crashed, mismatches, unsafe_ending
from uamflight_sim.campaign.report import fault_table_md
from uamflight_sim.campaign.results import parse_table_errors, summarize, table_md
from uamflight_sim.campaign.runner import RESULTS_FILE, fault_keys, plan, record_for, refresh
from uamflight_sim.campaign.spec import Campaign, Expect, expand, load_and_expand
from uamflight_sim.commands.campaign import exit_code

REPO = Path(__file__).parents[2]
LANDED = {"outcome": "landed", "reason": "", "on_ground": True, "max_abs_incline_error_deg": 3.0}
ABORTED = {"outcome": "aborted", "reason": "servo_lost", "on_ground": True, "action": "abort-and-land"}


def _expect(**kw: Any) -> Expect:
    return Expect.model_validate({**LANDED, "action": "continue", **kw})


# --- the campaign file ------------------------------------------------------------------------------------


def test_the_fault_campaign_loads_with_every_expectation() -> None:
    _, specs = load_and_expand(REPO / "sim" / "scenarios" / "faults.yaml")
    assert len(specs) == 256 and all(s.expect is not None for s in specs)
    by_set = {s.set_name: s.expect for s in specs}
    assert by_set["servo-bus-high"] == Expect.model_validate(ABORTED)
    assert by_set["roof-missing"] is not None and by_set["roof-missing"].action == "abort-and-fly-home"
    assert by_set["gust"] is not None and by_set["gust"].max_abs_incline_error_deg == 3.0
    first = {s.set_name: s for s in reversed(specs)}
    assert fault_keys(first["servo-bus-low"]) == ["servo_bus.timeout_rate", "servo_bus.corrupt_rate"]
    assert fault_keys(first["gust"]) == ["gusts"]
    assert fault_keys(first["false-contact-active"]) == ["false_contact"]
    assert fault_keys(first["current-spikes"]) == [
        "current.spike_servo_id", "current.spike_rate_hz", "current.spike_a",
    ]  # fmt: skip
    assert by_set["current-dead"] is not None and by_set["current-dead"].outcome == "landed"
    assert fault_keys(first["low-battery"]) == ["battery.drain_start_s", "battery.drain_per_s"]


def test_expect_is_not_part_of_what_a_run_flies() -> None:
    sets = [{"name": "a", "runs": 2}]
    plain = expand(Campaign.model_validate({"sets": sets}))
    checked = expand(Campaign.model_validate({"sets": [{**sets[0], "expect": {**ABORTED}}]}))
    assert [s.digest for s in plain] == [s.digest for s in checked]  # adding expect: re-checks, not re-flies
    assert plain[0].expect is None and checked[0].expect == Expect.model_validate(ABORTED)


@pytest.mark.parametrize(
    ("expect", "needle"),
    [
        ({**ABORTED, "outcome": "failed"}, "outcome: Input should be 'landed' or 'aborted'"),
        ({**ABORTED, "action": "panic"}, "action: Input should be"),
        ({**ABORTED, "bogus": 1}, "bogus: Extra inputs are not permitted"),
        ({k: v for k, v in ABORTED.items() if k != "outcome"}, "outcome: Field required"),
        ({k: v for k, v in ABORTED.items() if k != "action"}, "action: Field required"),
        ({**ABORTED, "on_ground": "maybe"}, "on_ground: Input should be a valid boolean"),
        ({**LANDED, "action": "continue", "max_abs_incline_error_deg": 0.0}, "greater than 0"),
        ({**LANDED, "action": "continue", "max_abs_incline_error_deg": 1e3}, "less than or equal to 90"),
        ({**LANDED, "action": "continue", "max_abs_incline_error_deg": ".nan"}, "max_abs_incline_error_deg"),
        ({**ABORTED, "max_abs_incline_error_deg": 3.0}, "applies to outcome: landed only"),
        ({**ABORTED, "reason": ""}, "needs the reason"),
        ({**LANDED, "action": "continue", "reason": "servo_lost"}, "a landed run has no reason"),
        ({**ABORTED, "reason": "Servo Lost"}, "reason: String should match pattern"),
        ("aborted", "expect: Input should be a valid dictionary"),
    ],
)
def test_a_bad_expect_is_a_clear_error_with_file_path_and_line(
    expect: object, needle: str, tmp_path: Path
) -> None:
    f = tmp_path / "c.yaml"
    sets = [{"name": "ok", "expect": ABORTED}, {"name": "bad", "runs": 2, "expect": expect}]
    text = yaml.safe_dump({"name": "t", "sets": sets}, sort_keys=False).replace("'.nan'", ".nan")
    f.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_and_expand(f)
    (problem,) = info.value.problems
    assert problem.startswith(f"{f}: sets.1.expect"), problem
    assert needle in problem, problem
    line = int(problem.rsplit("(line ", 1)[1].rstrip(")"))  # in the bad set, at or below its expect
    assert line >= next(i + 1 for i, t in enumerate(text.splitlines()) if t.startswith("  expect") and i > 3)


def test_cli_bad_expect_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("name: t\nsets:\n  - name: a\n    expect: {outcome: crashed, action: hold}\n")
    assert main(["campaign", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{f}: sets.0.expect.outcome: Input should be 'landed' or 'aborted' (line 4)" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_help_documents_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["campaign", "--help"])
    out = capsys.readouterr().out
    for code in ("0  every run ended as expected", "1  some run", "2  bad input", "3  a run of a set", "130"):
        assert code in out


# --- the checks on synthetic summaries --------------------------------------------------------------------


def _summary(**kw: Any) -> dict[str, Any]:
    s = {
        "landed": True,
        "outcome": "landed",
        "reason": "",
        "message": "",
        "incline_error_deg": -0.4,
        "disarmed": True,
        "sim_time_s": 140.0,
    }
    return {**s, **kw}


ABORT_SUMMARY = _summary(landed=False, outcome="aborted", reason="servo_lost", incline_error_deg=None)


def test_a_matching_summary_has_no_mismatch() -> None:
    assert mismatches(_expect(), _summary()) == []
    assert mismatches(Expect.model_validate(ABORTED), ABORT_SUMMARY) == []
    assert mismatches(_expect(max_abs_incline_error_deg=None), _summary(incline_error_deg=None)) == []
    assert mismatches(_expect(), _summary(incline_error_deg=3.0)) == []  # the bound is inclusive


@pytest.mark.parametrize(
    ("expect", "summary", "expected"),
    [
        (
            _expect(),
            ABORT_SUMMARY,
            ["outcome 'aborted', expected 'landed'", "reason 'servo_lost', expected ''"],
        ),
        (
            Expect.model_validate(ABORTED),
            {**ABORT_SUMMARY, "reason": "low_battery"},
            ["reason 'low_battery', expected 'servo_lost'"],
        ),
        (
            Expect.model_validate(ABORTED),
            {**ABORT_SUMMARY, "disarmed": False},
            ["not on the ground at the end (disarmed False)"],
        ),
        (
            Expect.model_validate(ABORTED),
            {k: v for k, v in ABORT_SUMMARY.items() if k != "disarmed"},
            ["not on the ground at the end (disarmed None)"],
        ),
        (
            _expect(),
            _summary(landed=False, outcome="failed", reason="sim_time_exceeded", disarmed=True),
            [
                "outcome 'failed', expected 'landed'",
                "reason 'sim_time_exceeded', expected ''",
                "not on the ground at the end (outcome 'failed')",
            ],
        ),
        (_expect(), _summary(incline_error_deg=-3.5), ["|incline error| 3.50 deg > 3 deg"]),
        (
            _expect(),
            _summary(incline_error_deg=None),
            ["no incline estimate to check against the error bound"],
        ),
        (_expect(), _summary(landed=False), ["outcome 'landed' but not on the roof (landed false)"]),
        (_expect(on_ground=False), _summary(), ["ended disarmed on the ground, expected not"]),
        (
            _expect(),
            {"outcome": "failed", "reason": "worker_died", "message": "worker process killed by SIGSEGV"},
            [
                "outcome 'failed', expected 'landed'",
                "reason 'worker_died', expected ''",
                "not on the ground at the end (outcome 'failed')",
                "crashed (worker_died: worker process killed by SIGSEGV)",
            ],
        ),
    ],
)
def test_each_kind_of_mismatch(expect: Expect, summary: dict[str, Any], expected: list[str]) -> None:
    assert mismatches(expect, summary) == expected


@pytest.mark.parametrize(
    ("summary", "is_crash", "is_unsafe"),
    [
        (_summary(), False, False),
        (ABORT_SUMMARY, False, False),
        ({**ABORT_SUMMARY, "disarmed": False}, False, True),
        (_summary(outcome="failed", reason="sim_time_exceeded", disarmed=False), False, True),
        (_summary(outcome="failed", reason="exception"), True, True),  # run_sim raised
        ({"outcome": "failed", "reason": "worker_died"}, True, True),  # the process died
        ({"outcome": "failed", "reason": "worker_timeout"}, True, True),  # killed at the hard deadline
        (_summary(outcome="failed", reason="wall_time_exceeded", disarmed=False), True, True),
    ],
)
def test_crash_and_unsafe_ending(summary: dict[str, Any], is_crash: bool, is_unsafe: bool) -> None:
    assert crashed(summary) is is_crash and unsafe_ending(summary) is is_unsafe


def test_assess_without_expect_keeps_only_the_safety_flags() -> None:
    a = assess(None, _summary(disarmed=False))
    assert a == {
        "expect": None,
        "as_expected": None,
        "mismatch": [],
        "crashed": False,
        "unsafe_ending": True,
    }


# --- records, the fault table, summary.json and the exit code ---------------------------------------------


def _fault_campaign(**servo_expect: Any) -> list[Any]:
    return expand(
        Campaign.model_validate(
            {
                "name": "f",
                "sets": [
                    {"name": "paper", "runs": 1},
                    {
                        "name": "servo",
                        "runs": 3,
                        "set": {"faults.servo_bus.timeout_rate": 0.3},
                        "expect": ABORTED,
                    },
                    {
                        "name": "gust",
                        "runs": 2,
                        "base": {
                            "faults": {"gusts": [{"at_s": 40.0, "force_ned_n": [0, 8, 0], "duration_s": 2}]}
                        },
                        "expect": {**LANDED, "action": "continue", **servo_expect},
                    },
                ],
            }
        )
    )


def _records(specs: list[Any], summaries: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for s in specs:
        rec = record_for(s, summaries.get(s.run_id, ABORT_SUMMARY if s.set_name == "servo" else _summary()))
        if rec["expect"] is not None:
            rec.update(log_complete=True, log_problems=[])
        out.append(rec)
    return out


def test_fault_table_summary_and_exit_code() -> None:
    specs = _fault_campaign()
    recs = _records(specs, {})
    assert exit_code(recs) == 0
    summary = summarize(recs, "f")
    assert {k: summary[k] for k in ("runs", "outcome_as_expected", "crashes", "unsafe_endings")} == {
        "runs": 6,
        "outcome_as_expected": 5,
        "crashes": 0,
        "unsafe_endings": 0,
    }
    assert summary["logs_incomplete"] == 0 and summary["logs_checked"] == 5 and summary["landed"] == 3
    table = table_md(recs, "f")
    assert parse_table_errors(table) == {"paper": [-0.4], "servo": [None] * 3, "gust": [-0.4, -0.4]}
    section = table.split("## Faults: outcome vs expected\n", 1)[1]
    rows = [line for line in section.splitlines() if line.startswith("| ")]
    assert rows[0] == (
        "| Set | Faults injected | Expected | Runs | As expected | Crashes | Unsafe endings "
        "| Logs incomplete | Observed |"
    )
    assert rows[1] == (
        "| servo | servo_bus.timeout_rate | aborted/servo_lost; abort-and-land | 3 | 3/3 | 0 | 0 | 0 "
        "| aborted/servo_lost ×3 |"
    )
    assert rows[2] == "| gust | gusts | landed, abs. error ≤ 3°; continue | 2 | 2/2 | 0 | 0 | 0 | landed ×2 |"
    assert rows[3] == "| **Total** | | | 5 | 5/5 | 0 | 0 | 0 | aborted/servo_lost ×3, landed ×2 |"
    assert "paper" not in section  # a set without expect is only in the paper's table
    assert fault_table_md([r for r in recs if r["set"] == "paper"]) == ""


def test_every_problem_counts_and_sets_the_exit_code() -> None:
    specs = _fault_campaign()
    bad_landing = _summary(incline_error_deg=5.0)
    recs = _records(specs, {"gust-001": bad_landing})
    assert exit_code(recs) == 1
    table = table_md(recs, "f")
    assert "| gust | gusts | landed, abs. error ≤ 3°; continue | 2 | 1/2 |" in table
    assert "- gust-001: |incline error| 5.00 deg > 3 deg" in table
    died = {"outcome": "failed", "reason": "worker_died", "message": "worker process exit code 1"}
    recs = _records(specs, {"servo-001": died})
    assert exit_code(recs) == 3
    s = summarize(recs, "f")
    assert (s["crashes"], s["unsafe_endings"], s["outcome_as_expected"]) == (1, 1, 4)
    assert s["not_as_expected"][0]["run_id"] == "servo-001"
    assert {r["set"]: r["crashes"] for r in s["fault_sets"]} == {"servo": 1, "gust": 0}
    assert (
        "| servo | servo_bus.timeout_rate | aborted/servo_lost; abort-and-land | 3 | 2/3 | 1 | 1 | 0 |"
        in (table_md(recs, "f"))
    )
    recs = _records(specs, {})
    recs[1].update(log_complete=False, log_problems=["flight.mcap: no footer (cut short after 12 messages)"])
    assert exit_code(recs) == 3 and summarize(recs)["logs_incomplete"] == 1
    assert "- servo-000: log: flight.mcap: no footer (cut short after 12 messages)" in table_md(recs)
    # A set without expect keeps the old rule: not landed is 1, whatever its safety flags say.
    recs = _records(specs, {"paper-000": _summary(landed=False, outcome="failed", reason="exception")})
    assert exit_code(recs) == 1


def test_logs_not_checked_are_shown_as_such() -> None:
    recs = _records(_fault_campaign(), {})
    for r in recs[1:3]:
        r["log_complete"] = None
    assert "| 3/3 | 0 | 0 | 0 (2 not checked) |" in fault_table_md(recs)


def test_resume_rechecks_finished_runs_against_the_current_expect(tmp_path: Path) -> None:
    specs = _fault_campaign()
    recs = _records(specs, {})
    with (tmp_path / RESULTS_FILE).open("w") as f:
        for r in recs[:5]:
            f.write(json.dumps(r) + "\n")
    stricter = _fault_campaign(max_abs_incline_error_deg=0.1)
    p = plan(stricter, tmp_path, resume=True)
    assert [r["run_id"] for r in p.done] == [r["run_id"] for r in recs[:5]]
    assert [s.run_id for s in p.todo] == ["gust-001"]  # only the unfinished run flies; expect is not flown
    gust = p.done[4]
    assert gust["as_expected"] is False and gust["mismatch"] == ["|incline error| 0.40 deg > 0.1 deg"]
    assert gust["log_complete"] is True  # the log check is the one made when the run finished
    old = copy.deepcopy(recs[1])
    for k in ("faults", "expect", "as_expected", "mismatch", "crashed", "unsafe_ending", "log_complete"):
        old.pop(k)  # a record written before these checks existed
    (again,) = refresh([old], specs)
    assert again["as_expected"] is True and again["log_complete"] is None and again["faults"]
    assert counts([again])["logs_checked"] == 0
