"""Execute a campaign's runs on local processes or a Dask cluster; keep every finished run.

Each run is a separate process (PyBullet keeps global state per process, and a crash costs one run). The
workers return the summary and the trace; only this process writes into the output directory, so a remote
cluster needs no shared disk and results.jsonl has one writer (appended and flushed per run).
"""

from __future__ import annotations

import importlib
import json
import multiprocessing
import signal
import traceback
from collections.abc import Callable, Generator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uamflight.campaign.results import append_record, read_records
from uamflight.campaign.spec import RunSpec
from uamflight.errors import ConfigError, UamError

RESULTS_FILE = "results.jsonl"
SCHEDULER_TIMEOUT_S = 10.0  # connecting to a remote scheduler; a typo'd address fails after this
Outcome = tuple[str, dict[str, Any]]  # run id, {"summary": ..., "trace": ...}


def worker_run(payload: dict[str, Any]) -> dict[str, Any]:
    """One run in a worker: the scenario travels as plain data and is validated again here."""
    from sim.scenario import Scenario
    from uamflight.simrun import run_sim

    sc = Scenario.model_validate(payload["scenario"])
    try:
        rep = run_sim(scenario=sc, mode_3d=payload["mode_3d"], max_wall_s=payload["max_wall_s"])
    except Exception as exc:  # a bug in one run must not end the campaign: it is recorded and reported
        return {"summary": _crash_summary(sc.name, sc.seed, exc), "trace": None}
    return {"summary": rep.summary, "trace": rep.trace}


def _crash_summary(name: str, seed: int, exc: BaseException) -> dict[str, Any]:
    tb = traceback.format_exception(exc)
    return {
        "scenario": name,
        "seed": seed,
        "landed": False,
        "outcome": "failed",
        "reason": "exception",
        "message": f"{type(exc).__name__}: {exc} | {''.join(tb[-3:]).strip()[-600:]}",
        "incline_error_deg": None,
        "false_contacts": 0,
        "wall_time_s": 0.0,
    }


def _ignore_sigint() -> None:
    # Ctrl-C is the parent's to handle: it stops the workers itself and keeps what finished.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local(payloads: list[dict[str, Any]], jobs: int) -> Generator[Outcome, None, None]:
    # spawn, not fork: the parent runs a progress thread, and forking a threaded process can deadlock.
    ctx = multiprocessing.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_ignore_sigint)
    try:
        futs: dict[Future[dict[str, Any]], dict[str, Any]] = {ex.submit(worker_run, p): p for p in payloads}
        for f in as_completed(futs):
            p = futs[f]
            try:
                yield p["run_id"], f.result()
            except Exception as exc:  # the worker process died (segfault, OOM): this run failed
                yield p["run_id"], {"summary": _crash_summary(p["run_id"], p["scenario"]["seed"], exc)}
    except BaseException:
        # Interrupted: running workers would finish their runs for nothing; stop exactly our children.
        procs = list(getattr(ex, "_processes", {}).values())
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(timeout=5.0)
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _dask(payloads: list[dict[str, Any]], scheduler: str) -> Generator[Outcome, None, None]:
    try:
        # Any: distributed has no type hints, and it is an optional extra.
        dist: Any = importlib.import_module("distributed")
    except ImportError as exc:
        raise UamError(f"--scheduler needs Dask (pip install 'uamflight[cluster]'): {exc}") from exc
    try:
        client = dist.Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise UamError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
    try:
        # pure=False: same payload, still a new run (a retried campaign must not reuse a cached failure).
        futs = {client.submit(worker_run, p, pure=False, key=f"uamflight-{p['run_id']}"): p for p in payloads}
        try:
            for f in dist.as_completed(list(futs)):
                p = futs[f]
                try:
                    yield p["run_id"], f.result()
                except Exception as exc:  # a lost worker: this run failed, the others go on
                    yield p["run_id"], {"summary": _crash_summary(p["run_id"], p["scenario"]["seed"], exc)}
        except BaseException:
            client.cancel(list(futs))
            raise
    finally:
        client.close()


@dataclass
class Plan:
    """What a (resumed) campaign still has to do."""

    specs: list[RunSpec]
    done: list[dict[str, Any]]  # records of finished runs in this campaign
    todo: list[RunSpec]


def plan(specs: list[RunSpec], out_dir: Path, resume: bool) -> Plan:
    """Which runs still have to fly; refuse to mix results of a different campaign into out_dir."""
    existing = read_records(out_dir / RESULTS_FILE)
    if existing and not resume:
        raise ConfigError(
            [f"{out_dir}: holds {len(existing)} finished runs; pass --resume to continue, or another --out"]
        )
    by_id = {s.run_id: s for s in specs}
    stale = [
        r["run_id"] for r in existing if r["run_id"] in by_id and r.get("digest") != by_id[r["run_id"]].digest
    ]
    if stale:
        runs = ", ".join(stale[:5])
        raise ConfigError([f"{out_dir}: runs {runs} come from a different campaign file; use another --out"])
    done = {r["run_id"]: r for r in existing if r["run_id"] in by_id}
    return Plan(specs, list(done.values()), [s for s in specs if s.run_id not in done])


def record_for(spec: RunSpec, summary: dict[str, Any]) -> dict[str, Any]:
    return {
        "run_id": spec.run_id,
        "set": spec.set_name,
        "digest": spec.digest,
        "params": spec.params(),
        **summary,
    }


def write_run(out_dir: Path, spec: RunSpec, summary: dict[str, Any], trace: dict[str, Any] | None) -> Path:
    """runs/<id>/: summary.json, trace.json (the figures) and scenario.json (`uamflight sim --scenario`)."""
    d = out_dir / "runs" / spec.run_id
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(summary, indent=2))
    if trace is not None:
        (d / "trace.json").write_text(json.dumps(trace, default=list))
    (d / "scenario.json").write_text(json.dumps(spec.scenario.model_dump(mode="json"), indent=2))
    return d


def execute(
    p: Plan,
    out_dir: Path,
    *,
    jobs: int,
    scheduler: str | None = None,
    max_wall_s: float = 600.0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Fly `p.todo`; append each finished run to results.jsonl at once. Returns all records (done + new)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    by_id = {s.run_id: s for s in p.todo}
    payloads = [
        {
            "run_id": s.run_id,
            "scenario": s.scenario.model_dump(mode="json"),
            "mode_3d": s.mode_3d,
            "max_wall_s": max_wall_s,
        }
        for s in p.todo
    ]
    records = list(p.done)
    if not payloads:
        return records
    stream = _local(payloads, jobs) if scheduler is None else _dask(payloads, scheduler)
    # closing(): an interrupt while writing must stop the workers now, not when the generator is collected.
    with closing(stream), (out_dir / RESULTS_FILE).open("a") as f:
        for run_id, out in stream:
            spec = by_id[run_id]
            write_run(out_dir, spec, out["summary"], out.get("trace"))
            rec = record_for(spec, out["summary"])
            append_record(f, rec)
            records.append(rec)
            if on_record is not None:
                on_record(rec)
    return records
