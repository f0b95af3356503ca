"""The drone's own path end to end: `uamflight run --config config/sitl-wire.yaml` against `sitl serve`.

Two processes as a lab runs them: the world (`sitl serve`: a PX4-like autopilot on MAVLink/UDP, six servos
on a pty linked at a fixed path) and the service, started the way systemd starts it ($NOTIFY_SOCKET and
$WATCHDOG_USEC), with the shipped config (its ports moved to free ones, since tests run in parallel).
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.e2e.notify import Message, collect, statuses, watchdogs
from tests.e2e.wire_world import World, app_config
from uamflight.telemetry.log import read_log
from uamflight_sim.campaign.logcheck import check_log

# `alone`: both processes run in real time (see tests/e2e/test_wire.py).
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone]

UAMFLIGHT = [sys.executable, "-m", "uamflight.cli"]
WATCHDOG_USEC = 2_000_000  # the app pings every 1 s while healthy
RUN_LIMIT_S = 600.0  # a hang guard, far above the ~160 s a mission takes


def _run(
    config: Path, notify: tuple[str, socket.socket], on_message: Any = None
) -> tuple[subprocess.CompletedProcess[str], list[Message]]:
    addr, sock = notify
    env = dict(os.environ, NOTIFY_SOCKET=addr, WATCHDOG_USEC=str(WATCHDOG_USEC))
    proc = subprocess.Popen(
        [*UAMFLIGHT, "run", "--config", str(config)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return collect(proc, sock, RUN_LIMIT_S, on_message)


def _log(tmp_path: Path) -> Path:
    (path,) = (tmp_path / "logs").glob("flight-*.mcap")
    return path


def test_the_service_flies_the_wire_world_lands_on_the_roof_and_agrees_with_it(
    tmp_path: Path, world: World, notify_socket: tuple[str, socket.socket]
) -> None:
    assert any(re.search(rf"udpin://127\.0\.0\.1:{world.port}", line) for line in world.banner)
    assert world.link.is_symlink() and os.readlink(world.link).startswith("/dev/pts/")
    run, msgs = _run(app_config(tmp_path, world), notify_socket)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "mission landed" in run.stderr

    # systemd's view: STATUS per phase, READY once preflight passed, WATCHDOG pings while flying.
    names = [s.split()[0] for _, s in statuses(msgs)]
    assert names[0] == "preflight" and "takeoff" in names, names
    for phase in ("approach", "probe", "plan", "align", "set_arms", "land", "done"):
        assert phase in names, (phase, names)
    ready = [t for t, m in msgs if "READY=1" in m.splitlines()]
    assert len(ready) == 1 and any("READY=1" in m and "STATUS=takeoff" in m for _, m in msgs)
    t_done = next(t for t, s in statuses(msgs) if s.startswith("done"))
    flying = [t for t in watchdogs(msgs) if ready[0] <= t <= t_done]
    expected = (t_done - ready[0]) / (WATCHDOG_USEC / 2e6)
    assert len(flying) >= 0.5 * expected, (len(flying), expected)
    assert any("STOPPING=1" in m for _, m in msgs)

    # The flight log: complete to the end, with the plane the mission landed on.
    log = _log(tmp_path)
    contents = read_log(log)
    phases = [m.data for m in contents.topic("log") if m.data.get("text", "").startswith("phase ")]
    assert phases[-1]["text"] == "phase done"
    check = check_log(log, {"sim_time_s": phases[-1]["t_s"]})
    assert check.complete, check.problems
    (surface,) = [m.data for m in contents.topic("surface")]
    # The contacts the app took (a rejected event is logged on the same topic with no arm).
    contacts = [m.data for m in contents.topic("contact") if m.data["arm"] is not None]

    truth = world.stop()
    assert truth["stopped_by"] == "SIGTERM"
    # The world agrees: the vehicle rests on the roof, disarmed, the estimate within 0.5 deg of the truth
    # (the ideal profile: 0.08 deg mean over the paper protocol), every contact the app took a real touch.
    assert truth["final"]["resting_on_roof"], truth["final"]
    assert not truth["final"]["armed"]
    assert abs(surface["incline_deg"] - truth["roof"]["incline_deg"]) < 0.5, (surface, truth["roof"])
    assert contacts and {c["arm"] for c in contacts} <= {
        a for a, ts in truth["contacts"]["onsets_s"].items() if ts
    }
    assert truth["pacing"]["slip_s"] < 5.0, truth["pacing"]


def test_sigterm_in_the_air_flies_home_lands_and_exits_0(
    tmp_path: Path, world: World, notify_socket: tuple[str, socket.socket]
) -> None:
    sent: list[float] = []

    def on_message(t: float, msg: str, proc: subprocess.Popen[str]) -> None:
        if not sent and "STATUS=probe" in msg:
            time.sleep(1.0)
            proc.send_signal(signal.SIGTERM)
            sent.append(t)

    run, msgs = _run(app_config(tmp_path, world), notify_socket, on_message)
    assert sent, ("never reached the probe phase", run.stderr[-3000:], msgs)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "SIGTERM in the air" in run.stderr and "shutdown_signal" in run.stderr
    names = [s.split()[0] for _, s in statuses(msgs)]
    assert "failsafe" in names and "done" in names, names
    truth = world.stop()
    x, y, z = truth["final"]["pos_ned_m"]
    assert abs(x) < 0.3 and abs(y) < 0.3 and z > -0.3, truth["final"]  # back on the take-off ground
    assert not truth["final"]["armed"] and truth["final"]["touching_ground"], truth["final"]
    assert check_log(_log(tmp_path), {"sim_time_s": 0.0}).complete
