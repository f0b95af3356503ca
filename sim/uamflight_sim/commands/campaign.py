"""`uamflight campaign FILE`: many SITL runs in parallel -> results.jsonl, summary, paper table, figures.

Sets with `expect:` (fault sets, sim/scenarios/faults.yaml) are checked run by run against it and keep
each run's flight log; table.md then has a fault table too. Exit codes: see `EPILOG`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_NOT_AS_EXPECTED, EXIT_USAGE, EXIT_UNSAFE, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EPILOG = """exit codes:
  0  every run ended as expected: a run of a set with `expect:` matched it (outcome, reason, on the
     ground, error bound); a run of a set without `expect:` landed on the roof
  1  some run did not (table.md and the end of the output say which and why)
  2  bad input (command line or campaign file)
  3  a run of a set with `expect:` crashed (raised, its process died or timed out), did not end disarmed
     on the ground, or left an incomplete flight log (runs/<id>/flight.mcap); takes precedence over 1
  130  interrupted: the finished runs are kept, --resume flies only the rest"""


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "campaign",
        help="run a campaign of SITL runs in parallel; write the paper's table",
        description="Run every scenario x seed of a campaign file as parallel SITL runs; write\n"
        "results.jsonl, summary.json, table.md (printed) and figures into DIR. Sets with `expect:`\n"
        "are fault sets: each run is checked against it and keeps its flight log (runs/<id>/).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "file", type=Path, metavar="SCENARIOS.yaml", help="campaign file (e.g. sim/scenarios/paper.yaml)"
    )
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="parallel runs (default: CPU count)")
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="output directory (default: campaigns/NAME)"
    )
    p.add_argument(
        "--seeds", type=int, default=None, metavar="K", help="runs per variation, overriding the file"
    )
    p.add_argument(
        "--mission",
        type=Path,
        default=None,
        metavar="FILE",
        help="mission config every run flies (default: config/mission.yaml; e.g. config/seed-baseline.yaml); "
        "the default DIR is then campaigns/NAME-STEM",
    )
    p.add_argument(
        "--sets",
        default=None,
        metavar="A,B",
        help="fly only these sets of the file (comma-separated names; e.g. the short companion faults in CI)",
    )
    p.add_argument("--resume", action="store_true", help="keep DIR's finished runs, fly only the others")
    p.add_argument("--scheduler", metavar="ADDRESS", help="submit to a Dask cluster (tcp://host:8786)")
    p.add_argument("--figures-per-run", action="store_true", help="torque and YZ-path figures for every run")
    p.add_argument(
        "--max-wall-s",
        type=float,
        default=600.0,
        help="give up on one run after this wall time [s]; a local run not back 180 s later is killed",
    )
    p.set_defaults(func=run)


def _usage_error(msg: str) -> int:
    print(f"uamflight campaign: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


def run(args: argparse.Namespace) -> int:
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if not 1 <= jobs <= 256:
        return _usage_error("--jobs must be within 1..256")
    if args.seeds is not None and not 1 <= args.seeds <= 1000:
        return _usage_error("--seeds must be within 1..1000")
    if not 1.0 <= args.max_wall_s <= 86400.0:
        return _usage_error("--max-wall-s must be within 1..86400")
    from uamflight_sim.campaign.spec import load_and_expand

    campaign, specs = load_and_expand(args.file, args.seeds)  # ConfigError -> the problems, exit 2
    if args.sets is not None:
        wanted = [n.strip() for n in args.sets.split(",") if n.strip()]
        unknown = sorted(set(wanted) - {rs.name for rs in campaign.sets})
        if not wanted or unknown:
            names = ", ".join(rs.name for rs in campaign.sets)
            missing = ", ".join(unknown) or "(none given)"
            return _usage_error(f"--sets: no set {missing} in {args.file} (it has {names})")
        specs = [s for s in specs if s.set_name in wanted]
    mission: Path | None = args.mission
    if mission is not None:
        from uamflight.config import load_mission

        load_mission(mission)  # ConfigError -> exit 2 before any run flies
        mission = mission.resolve()  # the workers may run elsewhere than here
    name = campaign.name if mission is None else f"{campaign.name}-{mission.stem}"
    out_dir: Path = args.out if args.out is not None else Path("campaigns") / name
    try:
        from uamflight_sim.campaign import runner
        from uamflight_sim.campaign.plots import campaign_figures  # fail before flying, not after
    except ImportError as exc:
        print(
            f"uamflight campaign: needs the simulator and matplotlib (uamflight[sim,plot]): {exc}",
            file=sys.stderr,
        )
        return 1
    plan = runner.plan(specs, out_dir, args.resume, mission)
    order = [s.run_id for s in specs]
    where = f"Dask at {args.scheduler}" if args.scheduler else f"{jobs} local processes"
    wire = sum(s.path == "wire" for s in plan.todo)
    if wire and not args.scheduler:
        where += f" ({wire} on the wire path, in real time, one at a time)"
    print(
        f"campaign {campaign.name}: {len(specs)} runs in {len({s.set_name for s in specs})} sets, "
        f"{len(plan.done)} already "
        f"finished, {len(plan.todo)} to fly on {where} -> {out_dir}",
        file=sys.stderr,
    )
    interrupted = False
    records: list[dict[str, Any]] = list(plan.done)
    try:
        with _Progress(len(plan.todo), plan.done) as bar:
            records = runner.execute(
                plan,
                out_dir,
                jobs=jobs,
                scheduler=args.scheduler,
                max_wall_s=args.max_wall_s,
                on_record=bar.update,
                mission_path=mission,
            )
    except KeyboardInterrupt:
        interrupted = True
        from uamflight_sim.campaign.results import read_records

        records = runner.refresh(read_records(out_dir / runner.RESULTS_FILE), specs)
    _write_outputs(campaign.name, records, order, out_dir, len(specs), args.figures_per_run, campaign_figures)
    if interrupted:
        print(
            f"uamflight campaign: interrupted: {len(records)}/{len(specs)} runs finished and kept in "
            f"{out_dir}; run again with --resume to fly the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return exit_code(records)


def exit_code(records: list[dict[str, Any]]) -> int:
    """See `EPILOG`: sets without `expect:` keep the old rule (landed or 1)."""
    fault = [r for r in records if r.get("expect") is not None]
    from uamflight_sim.campaign.expect import log_incomplete

    if any(r.get("crashed") or r.get("unsafe_ending") or log_incomplete(r) for r in fault):
        return EXIT_UNSAFE
    others_landed = all(r.get("landed") for r in records if r.get("expect") is None)
    if not others_landed or any(r.get("as_expected") is not True for r in fault):
        return EXIT_NOT_AS_EXPECTED
    return EXIT_OK


def _write_outputs(
    name: str,
    records: list[dict[str, Any]],
    order: list[str],
    out_dir: Path,
    planned: int,
    per_run: bool,
    figs: Any,
) -> None:
    from uamflight_sim.campaign.results import ordered, summarize, table_md

    recs = ordered(records, order)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(recs, name, planned)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    table = table_md(recs, name)
    (out_dir / "table.md").write_text(table)
    paths = figs(recs, out_dir) if recs else []
    if per_run:
        from uamflight_sim.campaign.plots import run_figures

        for r in recs:
            d = out_dir / "runs" / r["run_id"]
            if (d / "trace.json").exists():
                paths += run_figures(d)
    print(table)
    rate = "n/a" if summary["landing_rate"] is None else f"{summary['landing_rate']:.1%}"
    mean = "n/a" if summary["mean_abs_error_deg"] is None else f"{summary['mean_abs_error_deg']:.2f} deg"
    print(
        f"runs {summary['runs']}/{planned}, landed {summary['landed']} ({rate}), mean abs error {mean}, "
        f"false contacts {summary['false_contacts']}"
    )
    fault_ids = {r["run_id"] for r in recs if r.get("expect") is not None}
    for miss in summary["not_landed"]:
        if miss["run_id"] in fault_ids:
            continue  # an abort may be what a fault set expects: the fault table lists what was not
        why = f"{miss['outcome']}: {miss['reason']} {miss['message'] or ''}".rstrip()
        print(f"  not landed: {miss['run_id']}: {why}")
    if fault_ids:
        print(
            f"fault runs {len(fault_ids)}: outcome as expected {summary['outcome_as_expected']}, crashes "
            f"{summary['crashes']}, unsafe endings {summary['unsafe_endings']}, logs incomplete "
            f"{summary['logs_incomplete']} ({summary['logs_checked']} checked)"
        )
    print(f"wrote {out_dir}/results.jsonl, summary.json, table.md and {len(paths)} figures", file=sys.stderr)


class _Progress:
    """rich progress bar on stderr: done/total, ETA, running mean abs error and landings (new runs)."""

    def __init__(self, total: int, done: list[dict[str, Any]]) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._records = list(done)
        self._console = Console(stderr=True)
        self._progress = Progress(
            TextColumn("[bold]runs"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            TextColumn("{task.fields[stats]}"),
            console=self._console,
        )
        self._task = self._progress.add_task("runs", total=total, stats=self._stats())

    def _stats(self) -> str:
        errs = [abs(r["incline_error_deg"]) for r in self._records if r.get("incline_error_deg") is not None]
        landed = sum(bool(r.get("landed")) for r in self._records)
        mean = f"{sum(errs) / len(errs):.2f}°" if errs else "n/a"
        fault = [r for r in self._records if r.get("expect") is not None]
        ok = sum(r.get("as_expected") is True for r in fault)
        extra = f"  as expected {ok}/{len(fault)}" if fault else ""
        return f"mean |err| {mean}  landed {landed}/{len(self._records)}{extra}"

    def update(self, rec: dict[str, Any]) -> None:
        self._records.append(rec)
        err = rec.get("incline_error_deg")
        what = "landed" if rec.get("landed") else f"NOT landed ({rec.get('outcome')}: {rec.get('reason')})"
        if rec.get("expect") is not None:
            from uamflight_sim.campaign.expect import log_incomplete

            ok = rec.get("as_expected") and not log_incomplete(rec)
            why = "; ".join(rec["mismatch"] + ([] if rec.get("log_cut_expected") else rec["log_problems"]))
            what = f"{rec.get('outcome')}/{rec.get('reason') or '-'}, "
            what += "as expected" if ok else f"NOT as expected: {why}"
        self._progress.console.print(
            f"{rec['run_id']}: {what}, error {'n/a' if err is None else f'{err:+.2f} deg'}, "
            f"{rec.get('wall_time_s', 0.0):.1f} s"
        )
        self._progress.update(self._task, advance=1, stats=self._stats())

    def __enter__(self) -> _Progress:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()
