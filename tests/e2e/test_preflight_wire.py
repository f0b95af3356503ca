"""`uamflight preflight` against `uamflight sitl serve`: all pass on the shipped wire config; a dead servo,
a wrong parameter, a stream below its rate each fail their own item with a clear line; `uamflight run`
refuses to take off (exit 4) when the checklist fails."""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.e2e.notify import collect, statuses
from tests.e2e.wire_world import UAMFLIGHT, World, app_config

# `alone`: the world runs in real time and the checklist measures stream rates in wall time.
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone]


def _preflight(config: Path, *extra: str) -> tuple[int, dict[str, Any], str]:
    r = subprocess.run(
        [*UAMFLIGHT, "preflight", "--config", str(config), *extra],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    data: dict[str, Any] = json.loads(r.stdout) if "--json" in extra else {}
    return r.returncode, data, r.stdout + r.stderr


def _failed(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {f"{i['group']} {i['name']}": i for i in data["items"] if not i["ok"]}


def test_everything_passes_on_the_shipped_wire_config(tmp_path: Path, world: World) -> None:
    config = app_config(tmp_path, world)
    code, data, _ = _preflight(config, "--json")
    assert code == 0 and data["ok"], _failed(data)
    names = {f"{i['group']} {i['name']}" for i in data["items"]}
    for expected in (
        "autopilot heartbeat",
        "autopilot param COM_OBL_RC_ACT",
        "autopilot rate imu",
        "autopilot position estimate",
        "servos right q2 (ID 32)",
        "servos pivot separation",
        "system log disk",
        "system clock",
    ):
        assert expected in names, names
    rate = next(i for i in data["items"] if i["name"] == "rate imu")
    assert float(rate["value"].split()[0]) >= 0.9 * 250.0
    code, _, text = _preflight(config)  # the human view: one line per item, the verdict last
    assert code == 0 and text.strip().splitlines()[-1].startswith("preflight: all ")
    assert not (tmp_path / "logs").exists()  # a check creates nothing


def test_a_dead_servo_and_a_wrong_parameter_fail_their_items(
    tmp_path: Path, worlds: Callable[..., World]
) -> None:
    w = worlds("--dead-servo", "32", "--param", "COM_OBL_RC_ACT=0")
    code, data, _ = _preflight(app_config(tmp_path, w), "--json")
    assert code == 1 and not data["ok"]
    failed = _failed(data)
    assert set(failed) == {"servos right q2 (ID 32)", "autopilot param COM_OBL_RC_ACT"}, failed
    assert failed["servos right q2 (ID 32)"]["value"] == "no reply"
    assert "uamflight servo scan" in failed["servos right q2 (ID 32)"]["fix"]
    assert failed["autopilot param COM_OBL_RC_ACT"]["value"] == "0"
    assert "COM_OBL_RC_ACT 5" in failed["autopilot param COM_OBL_RC_ACT"]["fix"]
    _, _, text = _preflight(app_config(tmp_path, w))
    assert "FAIL  servos" in text and "no reply" in text and "2 of " in text.splitlines()[-1]


def test_a_stream_below_its_rate_fails(tmp_path: Path, world: World) -> None:
    config = app_config(tmp_path, world)
    data = yaml.safe_load(config.read_text())
    data["flight"]["motor_rate_hz"] = 1000.0  # the simulated PX4 sends actuator outputs at 100 Hz at most
    config.write_text(yaml.safe_dump(data))
    code, out, _ = _preflight(config, "--json")
    assert code == 1
    failed = _failed(out)
    assert set(failed) == {"autopilot rate motors"}, failed
    assert float(failed["autopilot rate motors"]["value"].split()[0]) < 900.0


def test_run_refuses_to_take_off_when_the_checklist_fails(
    tmp_path: Path, worlds: Callable[..., World], notify_socket: Any
) -> None:
    w = worlds("--dead-servo", "1")
    addr, sock = notify_socket
    proc = subprocess.Popen(
        [*UAMFLIGHT, "run", "--config", str(app_config(tmp_path, w))],
        env=dict(os.environ, NOTIFY_SOCKET=addr),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    run, msgs = collect(proc, sock, 120.0)
    assert run.returncode == 4, run.stderr[-3000:]
    assert "preflight: servos left q1 (ID 1): no reply" in run.stderr
    assert "not taking off" in run.stderr
    assert any(s.startswith("preflight refused: servos left q1 (ID 1)") for _, s in statuses(msgs))
    assert not any("READY=1" in m for _, m in msgs)
    truth = w.stop()
    assert truth["autopilot"]["arm_commands"] == 0 and truth["autopilot"]["setpoints"] == 0
    assert not truth["final"]["armed"] and truth["final"]["touching_ground"]
