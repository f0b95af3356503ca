"""The ablation table: campaigns of one campaign file flown with different mission configs, side by side.

    .venv/bin/python tools/ablation.py campaigns/ablation-hardware-seed-baseline campaigns/ablation-hardware

Each argument is a campaign directory (its results.jsonl). A row per set in the order the runs were
written, and per directory the set's mean absolute and mean signed incline error (real - estimated), the
largest absolute error, the landings, and the change of the mean absolute error against the first set
(the campaign's baseline row, "ideal" in sim/scenarios/ablation-hardware.yaml). Runs that did not land
count in the landings only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any


def _sets(path: Path) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    with (path / "results.jsonl").open() as f:
        for line in f:
            row = json.loads(line)
            out.setdefault(row["set"], []).append(row)
    return out


def _stats(rows: list[dict[str, Any]]) -> tuple[float, float, float, int, int]:
    errs = [r["incline_error_deg"] for r in rows if r["landed"] and r["incline_error_deg"] is not None]
    if not errs:
        return float("nan"), float("nan"), float("nan"), 0, len(rows)
    abs_errs = [abs(e) for e in errs]
    return statistics.fmean(abs_errs), statistics.fmean(errs), max(abs_errs), len(errs), len(rows)


def table(dirs: list[Path]) -> str:
    per_dir = [_sets(d) for d in dirs]
    names = list(per_dir[0])
    head = "| Set |" + "".join(
        f" {d.name}: mean abs | signed | max | landed | vs {names[0]} |" for d in dirs
    )
    lines = [head, "|---|" + "---|---|---|---|---|" * len(dirs)]
    for name in names:
        cells = []
        for sets in per_dir:
            mean_abs, signed, worst, landed, n = _stats(sets.get(name, []))
            base = _stats(sets.get(names[0], []))[0]
            cells.append(
                f" {mean_abs:.2f} | {signed:+.2f} | {worst:.2f} | {landed}/{n} | {mean_abs - base:+.2f} |"
            )
        lines.append(f"| {name} |" + "".join(cells))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="campaign directories (results.jsonl)")
    args = ap.parse_args(argv)
    missing = [str(d) for d in args.dirs if not (d / "results.jsonl").is_file()]
    if missing:
        print(f"ablation: no results.jsonl in {', '.join(missing)}", file=sys.stderr)
        return 2
    print(table(args.dirs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
