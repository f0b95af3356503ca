"""Local worker processes for a campaign: one run at a time per process; a crash costs that run only.

concurrent.futures' ProcessPoolExecutor marks the whole pool broken when one worker dies (a segfault, the
OOM killer): every pending run would be recorded as failed with it, and it cannot stop one stuck run. Here
each of `jobs` slots is a spawned process that serves runs over a pipe. The parent waits on every busy
slot's pipe and process at once, with a hard deadline per run: a slot whose process dies (`worker_died`)
or overruns its deadline (`worker_timeout`, then killed) is recorded for that run alone and replaced by a
fresh process. Workers ignore SIGINT: Ctrl-C is the parent's, which stops exactly its own children.
The deadlines are wall time (time.monotonic) on purpose: they bound how long a host process may hang,
which a run's sim clock cannot tell (a stuck run's clock stops too).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import time
from collections import deque
from collections.abc import Callable, Generator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

Payload = dict[str, Any]
Worker = Callable[[Payload], dict[str, Any]]
# (payload, reason, message) -> the outcome recorded for a run that produced none
CrashOutcome = Callable[[Payload, str, str], dict[str, Any]]
_JOIN_S = 5.0


def _serve(conn: Connection, worker: Worker) -> None:
    """A worker process: run payloads until told to stop (None) or the parent goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            payload = conn.recv()
        except (EOFError, OSError):
            return
        if payload is None:
            return
        try:
            conn.send({"ok": worker(payload)})
        except Exception as exc:  # the worker raised, or its result does not pickle: this run only
            conn.send({"error": f"{type(exc).__name__}: {exc}"})


@dataclass
class _Slot:
    proc: BaseProcess
    conn: Connection
    payload: Payload | None = None
    deadline: float = 0.0


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


def run_local(
    payloads: list[Payload], jobs: int, worker: Worker, crash: CrashOutcome, hard_timeout_s: float
) -> Generator[tuple[Payload, dict[str, Any]], None, None]:
    """Yield (payload, outcome) as runs finish; `worker` must be a module-level function (spawn)."""
    ctx = multiprocessing.get_context("spawn")  # not fork: the parent has threads (the progress bar)
    todo = deque(payloads)
    slots: list[_Slot] = []

    def start() -> _Slot:
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(child, worker), name="uamflight-campaign-worker", daemon=True)
        proc.start()
        child.close()
        return _Slot(proc, parent)

    def give(slot: _Slot) -> None:
        slot.payload = todo.popleft() if todo else None
        if slot.payload is not None:
            slot.deadline = time.monotonic() + hard_timeout_s
            slot.conn.send(slot.payload)

    def kill(slot: _Slot) -> None:
        slot.proc.terminate()
        slot.proc.join(_JOIN_S)
        if slot.proc.is_alive():
            slot.proc.kill()
            slot.proc.join(_JOIN_S)
        slot.conn.close()

    try:
        for _ in range(min(jobs, len(todo))):
            slots.append(start())
            give(slots[-1])
        while busy := [s for s in slots if s.payload is not None]:
            timeout = max(0.0, min(s.deadline for s in busy) - time.monotonic())
            ready = set(wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout))
            for i, slot in enumerate(slots):
                payload = slot.payload
                if payload is None:
                    continue
                if slot.conn in ready or slot.proc.sentinel in ready:
                    try:
                        msg = slot.conn.recv() if slot.conn.poll() else None
                    except Exception:  # cut mid-message: the process died while sending
                        msg = None
                    if msg is not None:
                        give(slot)  # keep the process busy while the caller writes the result
                        ok = "error" not in msg
                        yield payload, msg["ok"] if ok else crash(payload, "exception", msg["error"])
                        continue
                    slot.proc.join(_JOIN_S)
                    out = crash(payload, "worker_died", f"worker process {_exit_text(slot.proc.exitcode)}")
                elif time.monotonic() >= slot.deadline:
                    out = crash(payload, "worker_timeout", f"no result within {hard_timeout_s:.0f} s: killed")
                else:
                    continue
                kill(slot)  # died or stuck: this run is recorded, a fresh process takes the slot
                slot.payload = None
                if todo:
                    slots[i] = start()
                    give(slots[i])
                yield payload, out
    except BaseException:
        for slot in slots:  # interrupted: running workers would finish their runs for nothing
            kill(slot)
        raise
    for slot in slots:
        with contextlib.suppress(OSError):
            slot.conn.send(None)
        slot.proc.join(_JOIN_S)
        if slot.proc.is_alive():
            kill(slot)
        slot.conn.close()
