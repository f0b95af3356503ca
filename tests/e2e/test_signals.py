"""`uamflight sim` as a service: sd_notify (READY, STATUS, WATCHDOG from the mission's health) and signals.

Subprocess tests against a fake `$NOTIFY_SOCKET` (a unix datagram socket bound by the test); each SITL run
is a few seconds of wall time.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable

import pytest

from tests.e2e.notify import Message, collect, statuses, watchdogs

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

UAMFLIGHT = [sys.executable, "-m", "uamflight.cli"]
WATCHDOG_USEC = 200_000  # the app pings every 0.1 s while healthy


def fly(
    notify: tuple[str, socket.socket],
    *args: str,
    on_message: Callable[[float, str, subprocess.Popen[str]], None] | None = None,
    timeout_s: float = 120.0,
) -> tuple[subprocess.CompletedProcess[str], list[Message]]:
    """Run `uamflight sim --json ARGS`, collecting every notification with its arrival time [s]."""
    addr, sock = notify
    env = dict(os.environ, NOTIFY_SOCKET=addr, WATCHDOG_USEC=str(WATCHDOG_USEC))
    proc = subprocess.Popen(
        [*UAMFLIGHT, "sim", "--json", "--slope", "20.6", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return collect(proc, sock, timeout_s, on_message)


def test_ready_status_watchdog_and_no_watchdog_when_the_mission_stalls(
    notify_socket: tuple[str, socket.socket],
) -> None:
    stall_wall_s = 3.0
    run, msgs = fly(notify_socket, "--debug-stall-at", "40", "--debug-stall-for", str(stall_wall_s))
    st = statuses(msgs)
    names = [s for _, s in st]
    assert names[0].startswith("preflight"), names
    ready = [t for t, m in msgs if "READY=1" in m.splitlines()]
    assert len(ready) == 1, msgs
    # READY comes once preflight passed (links and servos up), with the take-off status.
    assert any("READY=1" in m and "STATUS=takeoff" in m for _, m in msgs)
    assert any(s.startswith("approach") for s in names) and any(s.startswith("probe") for s in names)
    t_stall = next(t for t, s in st if s.startswith("debug: mission stalled"))
    wd = watchdogs(msgs)
    flying = [t for t in wd if ready[0] <= t <= t_stall]
    # Healthy: pings at ~10 Hz (half of WATCHDOG_USEC); a loaded CI machine gets some slack.
    expected = (t_stall - ready[0]) / (WATCHDOG_USEC / 2e6)
    assert len(flying) >= 0.4 * expected, (len(flying), expected)
    gaps = [b - a for a, b in itertools.pairwise(flying)]
    # Wall clock on purpose: systemd's watchdog is wall time. The unit's WatchdogSec is 10 s; 1.0 s is a
    # tenth of it, and 0.9 s above the 0.1 s ping period, where a loaded CI machine stalls a process for
    # 20-370 ms (measured, tests/backends/feetech/conftest.py).
    assert gaps and max(gaps) < 1.0, gaps
    # Stalled: at most the one ping already due (heartbeats from just before the stall), then silence.
    during = [t for t in wd if t_stall + 0.25 < t < t_stall + stall_wall_s - 0.2]
    assert during == [], during
    assert run.returncode in (0, 1), run.stderr[-2000:]
    assert "mission stalls at t 40.00 s" in run.stderr


def test_sigterm_in_flight_flies_home_lands_and_exits_0(notify_socket: tuple[str, socket.socket]) -> None:
    sent: list[float] = []

    def on_message(t: float, msg: str, proc: subprocess.Popen[str]) -> None:
        if not sent and "STATUS=probe" in msg:
            time.sleep(0.3)
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.2)
            proc.send_signal(signal.SIGTERM)  # a second one during the landing is ignored
            sent.append(t)

    run, msgs = fly(notify_socket, on_message=on_message)
    assert sent, "never reached the probe phase"
    assert run.returncode == 0, run.stderr[-2000:]
    s = json.loads(run.stdout)
    assert s["outcome"] == "aborted" and s["reason"] == "shutdown_signal", s
    assert "SIGTERM" in s["message"]
    assert s["disarmed"]
    names = [p["name"] for p in s["phases"]]
    assert "failsafe" in names and names[-1] == "done", names
    x, y, z = s["final_pos_ned_m"]
    assert abs(x) < 0.3 and abs(y) < 0.3 and z > -0.3, s["final_pos_ned_m"]  # back on the take-off ground
    assert "again while stopping" in run.stderr and "ignored" in run.stderr
    assert any("STOPPING=1" in m for _, m in msgs)


def test_sigterm_on_the_ground_exits_0_at_once(notify_socket: tuple[str, socket.socket]) -> None:
    sent: list[float] = []

    def on_message(t: float, msg: str, proc: subprocess.Popen[str]) -> None:
        if not sent and "STATUS=preflight" in msg:
            proc.send_signal(signal.SIGTERM)
            sent.append(time.monotonic())

    # The mission hangs in preflight (connecting) for a minute unless the signal stops it.
    run, msgs = fly(notify_socket, "--debug-stall-at", "0", "--debug-stall-for", "60", on_message=on_message)
    assert sent
    # Wall clock on purpose (the user waits in wall time). Nothing is armed and torque-off answers at once,
    # so the stop takes well under a second; 5 s leaves 10x the worst 370 ms stall of a loaded CI machine.
    assert time.monotonic() - sent[0] < 5.0
    assert run.returncode == 0, run.stderr[-2000:]
    s = json.loads(run.stdout)
    assert s["reason"] == "shutdown_signal" and "on the ground" in s["message"], s
    assert s["disarmed"]
    assert [p["name"] for p in s["phases"]] == ["preflight"]
    assert not any("READY=1" in m for _, m in msgs)  # it never got past preflight
