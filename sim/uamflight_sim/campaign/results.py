"""Campaign results: results.jsonl records, the summary statistics and the paper's table (table.md).

A record is one run_sim summary plus `set`, `run_id`, `digest`, `params` and the checks of
`uamflight_sim.campaign.runner.record_for` (`faults`, `expect`, `as_expected`, `mismatch`, `crashed`,
`unsafe_ending`, `log_complete`, `log_problems`). Errors are real - estimated (the paper's sign: positive
means the estimate is too low), as in the summary's `incline_error_deg`. Campaigns with fault sets
(`expect:`) get the fault table of `uamflight_sim.campaign.report` too; every campaign the sensing table of
`uamflight_sim.campaign.sensing` (latency, force at detection, flight time).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

from uamflight_sim.campaign.expect import counts
from uamflight_sim.campaign.report import fault_rows, fault_table_md, problems
from uamflight_sim.campaign.sensing import sensing_stats, sensing_table_md

PAPER_TABLE_MAX_RUNS = 10  # wider sets get one row per run instead of one column per run


def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of results.jsonl; a torn last line (killed mid-write) is ignored, as it never finished."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and "run_id" in rec:
            out.append(rec)
    return out


def append_record(f: TextIO, rec: dict[str, Any]) -> None:
    f.write(json.dumps(rec) + "\n")
    f.flush()  # Ctrl-C or a crash loses at most the run in flight


def _abs_errors(recs: Iterable[dict[str, Any]]) -> list[float]:
    return [abs(r["incline_error_deg"]) for r in recs if r.get("incline_error_deg") is not None]


def _coverage(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """How often the true incline lies within estimate +- incline_ci95_deg (calibrated: about 95 %)."""
    ci = [r for r in recs if r.get("incline_ci95_deg") is not None and r.get("incline_error_deg") is not None]
    inside = sum(abs(r["incline_error_deg"]) <= r["incline_ci95_deg"] for r in ci)
    return {
        "ci95_runs": len(ci),
        "ci95_covered": inside,
        "mean_incline_ci95_deg": sum(r["incline_ci95_deg"] for r in ci) / len(ci) if ci else None,
    }


def _stats(recs: list[dict[str, Any]]) -> dict[str, Any]:
    errs = _abs_errors(recs)
    herrs = [abs(r["heading_error_deg"]) for r in recs if r.get("heading_error_deg") is not None]
    landed = sum(bool(r.get("landed")) for r in recs)
    return {
        "runs": len(recs),
        "landed": landed,
        "landing_rate": landed / len(recs) if recs else None,
        "estimates": len(errs),
        "mean_abs_error_deg": sum(errs) / len(errs) if errs else None,
        "max_abs_error_deg": max(errs) if errs else None,
        "rms_error_deg": math.sqrt(sum(e * e for e in errs) / len(errs)) if errs else None,
        "mean_abs_heading_error_deg": sum(herrs) / len(herrs) if herrs else None,
        "false_contacts": sum(int(r.get("false_contacts") or 0) for r in recs),
        "mean_wall_time_s": sum(r.get("wall_time_s", 0.0) for r in recs) / len(recs) if recs else None,
        **counts(recs),
        **_coverage(recs),
    }


def ordered(records: list[dict[str, Any]], order: list[str] | None = None) -> list[dict[str, Any]]:
    """Records in campaign order (run id order within a set), whatever order they finished in."""
    rank = {rid: i for i, rid in enumerate(order or [])}
    return sorted(records, key=lambda r: (rank.get(r["run_id"], len(rank)), r["run_id"]))


def summarize(
    records: list[dict[str, Any]], name: str = "campaign", planned: int | None = None
) -> dict[str, Any]:
    sets: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        sets.setdefault(r["set"], []).append(r)
    not_landed = [
        {
            "run_id": r["run_id"],
            "outcome": r.get("outcome"),
            "reason": r.get("reason"),
            "message": r.get("message"),
        }
        for r in records
        if not r.get("landed")
    ]
    return {
        "campaign": name,
        "planned_runs": planned if planned is not None else len(records),
        **_stats(records),
        "sets": {k: _stats(v) for k, v in sets.items()},
        "not_landed": not_landed,
        "false_contact_runs": [r["run_id"] for r in records if r.get("false_contacts")],
        "fault_sets": fault_rows(records),
        "not_as_expected": problems(records),
        "sensing": sensing_stats(records),
    }


def _deg(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}°"


def _cell(r: dict[str, Any]) -> str:
    if r.get("incline_error_deg") is None:
        return f"n/a ({r.get('reason') or r.get('outcome')})"
    mark = "" if r.get("landed") else " ✗"  # an estimate but no landing: the table must not hide it
    return _deg(r["incline_error_deg"]) + mark


def table_md(records: list[dict[str, Any]], title: str = "campaign") -> str:
    """The paper's table: per set each run's error (real - estimated), set mean abs; total; landings."""
    sets: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        sets.setdefault(r["set"], []).append(r)
    total = _stats(records)
    lines = [f"# {title}: surface inclination estimation errors (real - estimated)", ""]
    width = max((len(v) for v in sets.values()), default=0)
    if width <= PAPER_TABLE_MAX_RUNS:
        head = ["Set", *(f"Exp. {i + 1}" for i in range(width)), "Set avg. abs."]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, recs in sets.items():
            cells = [_cell(r) for r in recs] + [""] * (width - len(recs))
            lines.append(
                f"| {name} | " + " | ".join(cells) + f" | {_deg(_stats(recs)['mean_abs_error_deg'])} |"
            )
        lines.append(
            "| " + " | ".join([""] * width) + f" | **Total** | {_deg(total['mean_abs_error_deg'])} |"
        )
    else:
        head = ["Set", "Run", "True", "Estimated", "Error", "Landed", "Reason"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, recs in sets.items():
            for r in recs:
                row = [
                    name,
                    r["run_id"],
                    _deg(r.get("true_incline_deg")),
                    _deg(r.get("estimated_incline_deg")),
                ]
                row += [_cell(r), "yes" if r.get("landed") else "no", r.get("reason") or ""]
                lines.append("| " + " | ".join(row) + " |")
        lines += ["", "| Set | Runs | Set avg. abs. | Max abs. | Landed |", "|---|---|---|---|---|"]
        for name, recs in sets.items():
            st = _stats(recs)
            mean, worst = _deg(st["mean_abs_error_deg"]), _deg(st["max_abs_error_deg"])
            lines.append(f"| {name} | {st['runs']} | {mean} | {worst} | {st['landed']}/{st['runs']} |")
        lines.append(
            f"| **Total** | {total['runs']} | {_deg(total['mean_abs_error_deg'])} | "
            f"{_deg(total['max_abs_error_deg'])} | {total['landed']}/{total['runs']} |"
        )
    lines += [
        "",
        f"Landings: {total['landed']}/{total['runs']}. False contacts: {total['false_contacts']}. "
        f"Max abs. error: {_deg(total['max_abs_error_deg'])}.",
    ]
    if total["ci95_runs"]:
        lines.append(
            f"True incline within the 95 % interval: {total['ci95_covered']}/{total['ci95_runs']} "
            f"(mean half-width {_deg(total['mean_incline_ci95_deg'])})."
        )
    faults = fault_table_md(records)
    sensing = sensing_table_md(records)
    return "\n".join(lines) + "\n" + ("\n" + faults if faults else "") + ("\n" + sensing if sensing else "")


_NUM = re.compile(r"^(-?\d+\.\d+)°")


def parse_table_errors(text: str) -> dict[str, list[float | None]]:
    """Per-set error cells of a paper-format table.md (the test that the table matches results.jsonl)."""
    out: dict[str, list[float | None]] = {}
    for line in text.splitlines():
        if line.startswith("## "):  # the fault table follows: not the paper's format
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or cells[0] in ("Set", "") or cells[0].startswith("---"):
            continue
        vals: list[float | None] = []
        for c in cells[1:-1]:
            m = _NUM.match(c)
            if m:
                vals.append(float(m.group(1)))
            elif c.startswith("n/a"):
                vals.append(None)
        out[cells[0]] = vals
    return out
