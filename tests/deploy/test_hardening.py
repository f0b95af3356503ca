"""MemoryDenyWriteExecute=yes in the unit: the drone's stack must run without writable+executable memory.

The kernel's own rule (prctl PR_SET_MDWE, REFUSE_EXEC_GAIN; Linux >= 6.3) is what systemd's seccomp
filter enforces: no mapping both writable and executable, no mprotect that adds PROT_EXEC.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys
from pathlib import Path

import pytest

PR_SET_MDWE, PR_GET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN = 65, 66, 1

CHILD = r"""
import ctypes, json, sys
libc = ctypes.CDLL(None, use_errno=True)
if libc.prctl(65, 1, 0, 0, 0) != 0 or libc.prctl(66, 0, 0, 0, 0) != 1:
    sys.exit(77)
# The rule is on: a W+X mapping is refused (so the check below can fail).
import mmap
try:
    mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
    sys.exit(3)
except PermissionError:
    pass
import numpy as np
assert np.linalg.solve(np.eye(3) * 2.0, np.ones(3))[0] == 0.5
from uamflight.config import load_app, load_mission, load_vehicle
load_app(sys.argv[1]); load_vehicle(); load_mission()
import zenoh
cfg = {"mode": "peer", "listen": {"endpoints": ["tcp/127.0.0.1:0"]}}
cfg["scouting"] = {"multicast": {"enabled": False}}
s = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
s.put("uam/test/x", b"1"); s.close()
cb = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int)(lambda x: 2 * x)  # libffi closures (MAVSDK's callbacks)
assert cb(21) == 42
import uamflight.backends.feetech.arms, uamflight.telemetry.log, uamflight.app
try:
    from mavsdk.cmavsdk_loader import _find_library
    _find_library()
except ImportError:
    pass
print("ok")
"""


def _mdwe_supported() -> bool:
    libc = ctypes.CDLL(None, use_errno=True)
    return bool(libc.prctl(PR_GET_MDWE, 0, 0, 0, 0) >= 0)


@pytest.mark.skipif(not sys.platform.startswith("linux") or not _mdwe_supported(), reason="Linux >= 6.3")
def test_drone_stack_runs_under_memory_deny_write_execute() -> None:
    flight_yaml = Path(__file__).resolve().parents[2] / "config" / "flight.yaml"
    r = subprocess.run(
        [sys.executable, "-c", CHILD, str(flight_yaml)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    if r.returncode == 77:
        pytest.skip("PR_SET_MDWE refused")
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout + r.stderr
