"""Execute a campaign's runs on local processes or a Dask cluster; keep every finished run.

Each run is a separate process (PyBullet keeps global state per process, and a crash costs one run:
`uamflight_sim.campaign.pool`). The workers return the summary and the trace; this process writes them into
the output directory, so a remote cluster needs no shared disk and results.jsonl has one writer (appended
and flushed per run). Runs of a set with `expect:` also keep their flight log, runs/<id>/flight.mcap: a
local worker writes it there itself (a run that dies keeps its log up to the last chunk), a Dask worker
returns its bytes. Each record then gets the checks of `uamflight_sim.campaign.expect` and `.logcheck`.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import shutil
import tempfile
import traceback
from collections.abc import Callable, Generator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uamflight.errors import ConfigError, UamError
from uamflight_sim.campaign.expect import assess
from uamflight_sim.campaign.logcheck import LOG_FILE, check_log
from uamflight_sim.campaign.pool import run_local
from uamflight_sim.campaign.results import append_record, read_records
from uamflight_sim.campaign.spec import RunSpec

RESULTS_FILE = "results.jsonl"
SCHEDULER_TIMEOUT_S = 10.0  # connecting to a remote scheduler; a typo'd address fails after this
# A local run that has not returned this long after run_sim's own wall-time backstop (which also covers
# the flight log's final drain, up to 120 s) is stuck where asyncio cannot stop it: killed, recorded.
HARD_TIMEOUT_GRACE_S = 180.0
Outcome = tuple[str, dict[str, Any]]  # run id, {"summary": ..., "trace": ..., "log_bytes"?: ...}


def worker_run(payload: dict[str, Any]) -> dict[str, Any]:
    """One run in a worker: the scenario travels as plain data and is validated again here."""
    from uamflight_sim.inprocess.run import RunOptions, run_sim
    from uamflight_sim.scenario import Scenario

    sc = Scenario.model_validate(payload["scenario"])
    tmp = None
    log: Path | None = None
    if payload.get("flight_log"):
        if payload.get("log_path"):
            log = Path(payload["log_path"])
            log.unlink(missing_ok=True)  # a resumed run's partial log from before must not pass as this one
        else:  # no shared disk (Dask): write locally, send the bytes back
            tmp = Path(tempfile.mkdtemp(prefix="uamflight-run-"))
            log = tmp / LOG_FILE
    try:
        try:
            mission = payload.get("mission_path")  # None: the default config/mission.yaml
            fly = (
                functools.partial(_wire_run, companion=payload["companion"])
                if payload.get("path") == "wire"
                else run_sim
            )
            rep = fly(
                scenario=sc,
                mode_3d=payload["mode_3d"],
                max_wall_s=payload["max_wall_s"],
                options=RunOptions(mcap_path=log),
                mission_overrides=payload.get("mission_overrides") or {},
                **({} if mission is None else {"mission_path": mission}),
            )
            out: dict[str, Any] = {"summary": rep.summary, "trace": rep.trace}
        except Exception as exc:  # a bug in one run must not end the campaign: it is recorded and reported
            out = {"summary": _crash_summary(sc.name, sc.seed, "exception", _describe(exc)), "trace": None}
        if tmp is not None and log is not None and log.exists():
            out["log_bytes"] = log.read_bytes()
        return out
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _wire_run(*, companion: list[dict[str, Any]], **kw: Any) -> Any:
    """A wire-level run (`uamflight sim --wire`) with its companion faults, validated again here."""
    from pydantic import TypeAdapter

    from uamflight_sim.wire.companion import CompanionFault
    from uamflight_sim.wire.run import run_wire

    faults = TypeAdapter(list[CompanionFault]).validate_python(companion)
    return run_wire(companion=faults, **kw)


def _describe(exc: BaseException) -> str:
    tb = traceback.format_exception(exc)
    return f"{type(exc).__name__}: {exc} | {''.join(tb[-3:]).strip()[-600:]}"


def _crash_summary(name: str, seed: int, reason: str, message: str) -> dict[str, Any]:
    """The summary of a run that never produced its own (`uamflight_sim.campaign.expect.CRASH_REASONS`)."""
    return {
        "scenario": name,
        "seed": seed,
        "landed": False,
        "outcome": "failed",
        "reason": reason,
        "message": message,
        "incline_error_deg": None,
        "false_contacts": 0,
        "wall_time_s": 0.0,
    }


def _crash_outcome(payload: dict[str, Any], reason: str, message: str) -> dict[str, Any]:
    return {"summary": _crash_summary(payload["run_id"], payload["scenario"]["seed"], reason, message)}


def _local(
    payloads: list[dict[str, Any]], jobs: int, hard_timeout_s: float
) -> Generator[Outcome, None, None]:
    for p, out in run_local(payloads, jobs, worker_run, _crash_outcome, hard_timeout_s):
        yield p["run_id"], out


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
                    why = "worker_died" if type(exc).__name__ == "KilledWorker" else "exception"
                    yield p["run_id"], _crash_outcome(p, why, _describe(exc))
        except BaseException:
            client.cancel(list(futs))
            raise
    finally:
        client.close()


def _chain(*streams: Generator[Outcome, None, None]) -> Generator[Outcome, None, None]:
    """One stream after the other; closing it closes every one (their workers stop)."""
    try:
        for st in streams:
            yield from st
    finally:
        for st in streams:
            st.close()


@dataclass
class Plan:
    """What a (resumed) campaign still has to do."""

    specs: list[RunSpec]
    done: list[dict[str, Any]]  # records of finished runs in this campaign
    todo: list[RunSpec]


def mission_digest(mission_path: Path | None) -> str:
    """Identity of the mission config the runs fly (its bytes; None: the default config/mission.yaml)."""
    from uamflight.config import CONFIG_DIR

    path = mission_path if mission_path is not None else CONFIG_DIR / "mission.yaml"
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def plan(specs: list[RunSpec], out_dir: Path, resume: bool, mission_path: Path | None = None) -> Plan:
    """Which runs still have to fly; refuse to mix results of a different campaign into out_dir.

    A run flown with another mission config (`--mission`, or an edited config/mission.yaml) is not reused:
    the scenario digest alone would let `--resume` mix two methods in one table."""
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
    md = mission_digest(mission_path)
    other = [r["run_id"] for r in existing if r["run_id"] in by_id and r.get("mission_digest", md) != md]
    if other:
        runs = ", ".join(other[:5])
        raise ConfigError(
            [f"{out_dir}: runs {runs} were flown with another mission config; use another --out"]
        )
    done = {r["run_id"]: r for r in existing if r["run_id"] in by_id}
    return Plan(specs, refresh(list(done.values()), specs), [s for s in specs if s.run_id not in done])


def refresh(records: list[dict[str, Any]], specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Finished runs checked against the campaign file's current `expect:` (not part of the digest: editing
    it re-checks, it does not re-fly). results.jsonl keeps the check made when each run finished; the log
    check is not redone (a record from before log checks has `log_complete` None: not checked)."""
    by_id = {s.run_id: s for s in specs}
    out = []
    for r in records:
        spec = by_id.get(r["run_id"])
        if spec is None:
            continue
        out.append({"faults": fault_keys(spec), "log_complete": None, "log_problems": [], **r})
        out[-1].update(assess(spec.expect, r))
    return out


def fault_keys(spec: RunSpec) -> list[str]:
    """The faults a run injects, as keys of the scenario's `faults:` (a gust list or a false contact: one)."""
    faults = spec.scenario.faults
    keys = []
    for name, value in faults.model_dump(mode="json", exclude_defaults=True).items():
        if isinstance(value, dict) and type(faults).model_fields[name].default is not None:
            keys += [f"{name}.{k}" for k in value]
        else:
            keys.append(name)
    return keys


def keeps_log(spec: RunSpec) -> bool:
    """Fault sets (with `expect:`) keep and check each run's flight log; the others fly as before."""
    return spec.expect is not None


def record_for(spec: RunSpec, summary: dict[str, Any], out_dir: Path | None = None) -> dict[str, Any]:
    """results.jsonl's record: the summary, the run's identity and parameters, and its checks."""
    log: dict[str, Any] = {"log_complete": None, "log_problems": []}
    if out_dir is not None and keeps_log(spec):
        chk = check_log(out_dir / "runs" / spec.run_id / LOG_FILE, summary)
        log = {"log_complete": chk.complete, "log_problems": chk.problems}
    checks = assess(spec.expect, summary)
    if spec.expect is not None and spec.expect.log == "cut":
        # A full disk: the log is cut by design; what must hold is that the run says so.
        log["log_cut_expected"] = True
        if not (summary.get("flight_log") or {}).get("write_error"):
            checks["mismatch"] = [*checks["mismatch"], "the log was to be cut, the summary names no error"]
            checks["as_expected"] = False
    return {
        "run_id": spec.run_id,
        "set": spec.set_name,
        "digest": spec.digest,
        "params": spec.params(),
        **summary,
        "faults": fault_keys(spec) + [f"companion.{f.kind}" for f in spec.companion],
        **checks,
        **log,
    }


def write_run(
    out_dir: Path,
    spec: RunSpec,
    summary: dict[str, Any],
    trace: dict[str, Any] | None,
    log_bytes: bytes | None = None,
) -> Path:
    """runs/<id>/: summary.json, trace.json (the figures), scenario.json (`uamflight sim --scenario`) and,
    for a fault set, flight.mcap (written by a local worker itself, or from the bytes a remote one sent)."""
    d = out_dir / "runs" / spec.run_id
    d.mkdir(parents=True, exist_ok=True)
    if log_bytes is not None:
        (d / LOG_FILE).write_bytes(log_bytes)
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
    hard_timeout_s: float | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    mission_path: Path | None = None,
) -> list[dict[str, Any]]:
    """Fly `p.todo`; append each finished run to results.jsonl at once. Returns all records (done + new).

    `mission_path`: the mission config every run flies (None: config/mission.yaml)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    by_id = {s.run_id: s for s in p.todo}
    payloads = [
        {
            "run_id": s.run_id,
            "scenario": s.scenario.model_dump(mode="json"),
            "mode_3d": s.mode_3d,
            "max_wall_s": max_wall_s,
            "mission_path": None if mission_path is None else str(mission_path),
            "mission_overrides": s.mission,
            "path": s.path,
            "companion": [f.model_dump(mode="json") for f in s.companion],
            "flight_log": keeps_log(s),
            # A local worker writes the log in place; a cluster's has no shared disk (None: bytes back).
            "log_path": str((out_dir / "runs" / s.run_id / LOG_FILE).resolve())
            if scheduler is None
            else None,
        }
        for s in p.todo
    ]
    md = mission_digest(mission_path)
    records = list(p.done)
    if not payloads:
        return records
    hard = hard_timeout_s if hard_timeout_s is not None else max_wall_s + HARD_TIMEOUT_GRACE_S
    wire = [pl for pl in payloads if pl["path"] == "wire"]
    if wire and scheduler is not None:
        raise ConfigError(
            [f"{len(wire)} runs fly the wire path (real time, a world process beside each): run them locally"]
        )
    # Wire runs are real time: a second one beside them starves both (tests/e2e/test_wire.py), so they fly
    # one at a time, after the in-process runs.
    inproc = [pl for pl in payloads if pl["path"] != "wire"]
    stream = (
        _dask(payloads, scheduler)
        if scheduler is not None
        else _chain(_local(inproc, jobs, hard), _local(wire, 1, hard))
    )
    # closing(): an interrupt while writing must stop the workers now, not when the generator is collected.
    with closing(stream), (out_dir / RESULTS_FILE).open("a") as f:
        for run_id, out in stream:
            spec = by_id[run_id]
            write_run(out_dir, spec, out["summary"], out.get("trace"), out.get("log_bytes"))
            rec = {**record_for(spec, out["summary"], out_dir), "mission_digest": md}
            append_record(f, rec)
            records.append(rec)
            if on_record is not None:
                on_record(rec)
    return records
