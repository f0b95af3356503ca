"""A run's ending against its set's `expect:`, and the safety flags every run gets (pure, no I/O).

The summary is the `uamflight sim --json` object (docs/sim-summary.schema.json), or the runner's crash
summary when the run never produced one. The checks:

- outcome and reason equal the expected ones;
- on the ground: `disarmed` is true and the outcome is not `failed` (expect `on_ground: true`);
- the incline error bound, for expected landings: `|incline_error_deg| <= max_abs_incline_error_deg`;
- an expected landing also needs `landed` (on the roof, disarmed, mission complete).
"""

from __future__ import annotations

from typing import Any

from uamflight_sim.campaign.spec import Expect

# Reasons the runner gives a run that never ended by itself: run_sim raised, the worker process died, the
# runner killed it at its hard deadline, or run_sim's own wall-time backstop fired.
CRASH_REASONS = frozenset({"exception", "worker_died", "worker_timeout", "wall_time_exceeded"})


def crashed(summary: dict[str, Any]) -> bool:
    """The run's process raised, died or timed out (wall time), instead of ending the mission itself."""
    return summary.get("outcome") == "failed" and summary.get("reason") in CRASH_REASONS


def unsafe_ending(summary: dict[str, Any]) -> bool:
    """Not ended disarmed on the ground: `disarmed` false (or unknown), or the outcome `failed`."""
    return summary.get("disarmed") is not True or summary.get("outcome") == "failed"


def mismatches(expect: Expect, summary: dict[str, Any]) -> list[str]:
    """Every way the run's summary differs from `expect` (empty: as expected), one readable line each."""
    out: list[str] = []
    outcome, reason = summary.get("outcome"), summary.get("reason") or ""
    if outcome != expect.outcome:
        out.append(f"outcome {outcome!r}, expected {expect.outcome!r}")
    if reason != expect.reason:
        out.append(f"reason {reason!r}, expected {expect.reason!r}")
    ended_down = summary.get("disarmed") is True and outcome != "failed"
    if expect.on_ground and not ended_down:
        why = "outcome 'failed'" if outcome == "failed" else f"disarmed {summary.get('disarmed')}"
        out.append(f"not on the ground at the end ({why})")
    elif not expect.on_ground and ended_down:
        out.append("ended disarmed on the ground, expected not")
    if expect.outcome == "landed" and outcome == "landed":
        if not summary.get("landed"):
            out.append("outcome 'landed' but not on the roof (landed false)")
        bound = expect.max_abs_incline_error_deg
        err = summary.get("incline_error_deg")
        if bound is not None:
            if not isinstance(err, int | float):
                out.append("no incline estimate to check against the error bound")
            elif abs(err) > bound:
                out.append(f"|incline error| {abs(err):.2f} deg > {bound:g} deg")
    if crashed(summary):
        msg = ((summary.get("message") or "").splitlines() or [""])[0][:200]
        out.append(f"crashed ({reason}{': ' + msg if msg else ''})")
    return out


def assess(expect: Expect | None, summary: dict[str, Any]) -> dict[str, Any]:
    """The record fields that depend on the summary and the set's expect (not the log)."""
    miss = [] if expect is None else mismatches(expect, summary)
    return {
        "expect": None if expect is None else expect.model_dump(mode="json"),
        "as_expected": None if expect is None else not miss,
        "mismatch": miss,
        "crashed": crashed(summary),
        "unsafe_ending": unsafe_ending(summary),
    }


def log_incomplete(record: dict[str, Any]) -> bool:
    """The run's flight log is incomplete, and its set did not cut it on purpose (a full disk)."""
    return record.get("log_complete") is False and not record.get("log_cut_expected")


def counts(records: list[dict[str, Any]]) -> dict[str, int]:
    """The campaign's safety totals; a run without a kept flight log is not counted as incomplete."""
    return {
        "expected_runs": sum(r.get("expect") is not None for r in records),
        "outcome_as_expected": sum(r.get("as_expected") is True for r in records),
        "outcome_not_as_expected": sum(r.get("as_expected") is False for r in records),
        "crashes": sum(bool(r.get("crashed")) for r in records),
        "unsafe_endings": sum(bool(r.get("unsafe_ending")) for r in records),
        "logs_checked": sum(r.get("log_complete") is not None for r in records),
        # a log cut by the full disk its set injects is not counted: the set checks the run said so
        "logs_incomplete": sum(log_incomplete(r) for r in records),
        "logs_cut_as_expected": sum(
            r.get("log_complete") is False and bool(r.get("log_cut_expected")) for r in records
        ),
    }
