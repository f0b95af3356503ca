"""Workers for the pool tests: module level, so a spawned process can import them by name."""

from __future__ import annotations

import os
import signal
import time
from typing import Any


def work(payload: dict[str, Any]) -> dict[str, Any]:
    do = payload["do"]
    if do == "raise":
        raise ValueError("boom")
    if do == "exit":
        os._exit(7)
    if do == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if do == "hang":
        time.sleep(120.0)
    return {"summary": {"run_id": payload["run_id"], "pid": os.getpid()}}
