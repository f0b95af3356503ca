"""The calling thread's name at the OS level (Linux), so a profile by thread tells ours apart.

Python 3.11 names its threads only for itself; /proc/<pid>/task/<tid>/comm, `top -H` and `uamflight bench
app` see every thread of the process as "python" (MAVSDK's C++ core threads stay so). Best effort: the
name is a diagnostic, and where prctl is missing (not Linux) the thread simply keeps its name.
"""

from __future__ import annotations

import ctypes
import sys

_PR_SET_NAME = 15
_MAX_BYTES = 15  # the kernel's TASK_COMM_LEN - 1


def name_this_thread(name: str) -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_NAME, name.encode()[:_MAX_BYTES], 0, 0, 0)
    except (OSError, AttributeError):
        return  # no prctl here: the diagnostic name is lost, nothing else
