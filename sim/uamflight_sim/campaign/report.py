"""The fault table: per set with `expect:`, what was injected, what was expected, what happened.

Built from results.jsonl records only (their `faults`, `expect`, `as_expected`, `mismatch`, `crashed`,
`unsafe_ending`, `log_complete` fields; `uamflight_sim.campaign.runner.record_for`). Sets without `expect:`
are not in it (the paper's error table covers them).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from uamflight_sim.campaign.expect import counts, log_incomplete

MAX_LISTED = 50  # runs listed under the table with what went wrong; the rest are counted


def _observed(recs: list[dict[str, Any]]) -> dict[str, int]:
    """Outcome/reason histogram, most frequent first ("landed", "aborted/servo_lost", ...)."""
    c = Counter("/".join(x for x in (r.get("outcome") or "?", r.get("reason") or "") if x) for r in recs)
    return dict(sorted(c.items(), key=lambda kv: (-kv[1], kv[0])))


def _expected(e: dict[str, Any]) -> str:
    what = e["outcome"] + (f"/{e['reason']}" if e.get("reason") else "")
    if e.get("max_abs_incline_error_deg") is not None:
        what += f", abs. error ≤ {e['max_abs_incline_error_deg']:g}°"
    if not e.get("on_ground", True):
        what += ", not on the ground"
    return f"{what}; {e['action']}"


def fault_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per fault set (campaign order of the records), for summary.json and the table."""
    sets: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        if r.get("expect") is not None:
            sets.setdefault(r["set"], []).append(r)
    rows = []
    for name, recs in sets.items():
        faults = list(dict.fromkeys(k for r in recs for k in r.get("faults") or []))
        rows.append(
            {
                "set": name,
                "faults": faults,
                "expect": recs[-1]["expect"],
                "runs": len(recs),
                **counts(recs),
                "observed": _observed(recs),
            }
        )
    return rows


def problems(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The runs of fault sets that were not as expected, crashed, ended unsafely or left a bad log."""
    out = []
    for r in records:
        if r.get("expect") is None:
            continue
        bad = r.get("as_expected") is False or r.get("crashed") or r.get("unsafe_ending")
        if bad or log_incomplete(r):
            out.append(
                {
                    "run_id": r["run_id"],
                    "mismatch": list(r.get("mismatch") or []),
                    "log_problems": list(r.get("log_problems") or []),
                }
            )
    return out


def _cell(n: int, checked: int, runs: int) -> str:
    return str(n) if checked == runs else f"{n} ({runs - checked} not checked)"


def fault_table_md(records: list[dict[str, Any]]) -> str:
    """The table.md section (empty without fault sets); the same text is printed at the end."""
    rows = fault_rows(records)
    if not rows:
        return ""
    head = ["Set", "Faults injected", "Expected", "Runs", "As expected", "Crashes", "Unsafe endings"]
    head += ["Logs incomplete", "Observed"]
    lines = ["## Faults: outcome vs expected", ""]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def hist(h: dict[str, int]) -> str:
        return ", ".join(f"{k} ×{n}" for k, n in h.items())

    for row in rows:
        cells = [
            row["set"],
            ", ".join(row["faults"]) or "none",
            _expected(row["expect"]),
            str(row["runs"]),
            f"{row['outcome_as_expected']}/{row['runs']}",
            str(row["crashes"]),
            str(row["unsafe_endings"]),
            _cell(row["logs_incomplete"], row["logs_checked"], row["runs"]),
            hist(row["observed"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    fault_recs = [r for r in records if r.get("expect") is not None]
    tot = counts(fault_recs)
    n = len(fault_recs)
    lines.append(
        f"| **Total** | | | {n} | {tot['outcome_as_expected']}/{n} | {tot['crashes']} | "
        f"{tot['unsafe_endings']} | {_cell(tot['logs_incomplete'], tot['logs_checked'], n)} | "
        f"{hist(_observed(fault_recs))} |"
    )
    bad = problems(records)
    lines += [
        "",
        f"Fault runs: {tot['outcome_as_expected']}/{n} as expected, {tot['crashes']} crashes, "
        f"{tot['unsafe_endings']} unsafe endings, {tot['logs_incomplete']} incomplete flight logs "
        f"({tot['logs_checked']} checked).",
    ]
    if bad:
        lines += ["", "Not as expected, unsafe, crashed or with an incomplete log:", ""]
        for b in bad[:MAX_LISTED]:
            why = "; ".join(b["mismatch"] + [f"log: {p}" for p in b["log_problems"]]) or "see results.jsonl"
            lines.append(f"- {b['run_id']}: {why}")
        if len(bad) > MAX_LISTED:
            lines.append(f"- ... and {len(bad) - MAX_LISTED} more (results.jsonl: `as_expected`, `mismatch`)")
    return "\n".join(lines) + "\n"
