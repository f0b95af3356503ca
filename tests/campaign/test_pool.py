"""The local worker pool: a run that raises, dies or hangs costs that run only (fast: no simulation)."""

from __future__ import annotations

import multiprocessing
import time
from typing import Any

from uamflight_sim.campaign.pool import run_local

from .pool_workers import work


def _crash(payload: dict[str, Any], reason: str, message: str) -> dict[str, Any]:
    return {"crash": reason, "message": message}


def _payloads(*kinds: str) -> list[dict[str, Any]]:
    return [{"run_id": f"r{i}-{k}", "do": k} for i, k in enumerate(kinds)]


# A run's deadline starts when it is handed over, and for a replacement worker that includes the spawn
# start-up (pool.py starts the process and sends the payload at once): 0.3 s here idle, and a loaded 2-core
# CI stalls a process for up to 0.37 s (tests/backends/feetech/conftest.py). 10 s leaves > 10x for an `ok`
# run on a fresh worker while still far below the 120 s the `hang` run would sleep.
HARD_TIMEOUT_S = 10.0


def test_each_failure_is_recorded_for_its_run_and_the_others_go_on() -> None:
    payloads = _payloads("ok", "exit", "ok", "raise", "segv", "ok", "hang", "ok")
    t0 = time.monotonic()
    got = {p["run_id"]: out for p, out in run_local(payloads, 2, work, _crash, hard_timeout_s=HARD_TIMEOUT_S)}
    assert time.monotonic() - t0 < 30.0  # the hang costs its 10 s deadline, not its 120 s sleep
    assert sorted(got) == sorted(p["run_id"] for p in payloads)  # every run exactly once
    assert [got[f"r{i}-ok"]["summary"]["run_id"] for i in (0, 2, 5, 7)] == [
        "r0-ok",
        "r2-ok",
        "r5-ok",
        "r7-ok",
    ]
    assert got["r1-exit"] == {"crash": "worker_died", "message": "worker process exit code 7"}
    assert got["r3-raise"] == {"crash": "exception", "message": "ValueError: boom"}
    assert got["r4-segv"] == {"crash": "worker_died", "message": "worker process killed by SIGSEGV"}
    assert got["r6-hang"] == {"crash": "worker_timeout", "message": "no result within 10 s: killed"}
    assert not multiprocessing.active_children()


def test_a_raising_run_keeps_its_process_and_a_dead_one_is_replaced() -> None:
    outs = [out for _, out in run_local(_payloads("ok", "raise", "ok", "exit", "ok"), 1, work, _crash, 60.0)]
    pids = [o["summary"]["pid"] for o in outs if "summary" in o]
    assert len(pids) == 3 and pids[0] == pids[1] != pids[2]


def test_closing_the_stream_stops_the_workers_at_once() -> None:
    stream = run_local(_payloads("ok", "hang", "hang", "ok"), 2, work, _crash, 60.0)
    first = next(stream)
    t0 = time.monotonic()
    stream.close()  # what the runner does on Ctrl-C
    assert first[0]["run_id"] in ("r0-ok", "r3-ok")
    assert time.monotonic() - t0 < 10.0
    assert not multiprocessing.active_children()
