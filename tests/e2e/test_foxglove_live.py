"""`uamflight sim --foxglove PORT`: a Foxglove WebSocket client sees the live streams and the 3-D scene."""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import subprocess
import sys

import pytest
from telemetry.foxglove_client import first_messages

from uamflight.config import ARM_SIDES
from uamflight.telemetry.scene import SCENE_TOPICS, WORLD

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_client_gets_the_advertised_channels_and_decodes_the_scene() -> None:
    port = _free_port()
    cmd = [sys.executable, "-m", "uamflight.cli", "sim", "--slope", "20.6", "--seed", "3", "--json"]
    cmd += ["--foxglove", str(port), "--speed", "4"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        want = {"/tf", "/scene/vehicle", "state", "observer"}
        info, channels, got = asyncio.run(first_messages(port, want, timeout_s=90.0))
    finally:
        proc.send_signal(signal.SIGINT)  # a service: it lands or stops, safely
        _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "Traceback" not in err, err[-2000:]  # stopped safely, as a service
    assert "time" in info["capabilities"]
    assert set(SCENE_TOPICS) <= set(channels)
    tf_ch = channels["/tf"]
    assert tf_ch["schemaName"] == "foxglove.FrameTransforms" and tf_ch["encoding"] == "json"
    assert json.loads(tf_ch["schema"])["title"] == "foxglove.FrameTransforms"
    log_ns, payload = got["/tf"]
    tfs = json.loads(payload)["transforms"]
    by_child = {tf["child_frame_id"]: tf for tf in tfs}
    for side in ARM_SIDES:  # a complete chain from every end-effector up to the display frame
        frame = f"arm_{side}/ee"
        while frame != WORLD:
            frame = by_child[frame]["parent_frame_id"]
    stamp = tfs[0]["timestamp"]
    assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == log_ns  # the flight's own time, not the wall's
    assert log_ns < 3600 * 1_000_000_000
    state = json.loads(got["state"][1])
    assert state["phase"] and len(state["pos_ned_m"]) == 3
    assert {e["id"] for e in json.loads(got["/scene/vehicle"][1])["entities"]} >= {"body", "arm_left/ee"}
    assert "foxglove: live view on ws://127.0.0.1:" in err
