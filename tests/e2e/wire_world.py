"""`uamflight sitl serve` as a subprocess for the drone-path tests, and the shipped wire config on it."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uamflight.config import CONFIG_DIR
from uamflight_sim.wire.process import free_udp_port

UAMFLIGHT = [sys.executable, "-m", "uamflight.cli"]


@dataclass
class World:
    proc: subprocess.Popen[str]
    port: int
    link: Path
    summary: Path
    banner: list[str]

    def stop(self) -> dict[str, Any]:
        """SIGTERM, exit 0, and the summary it wrote."""
        self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=30)
        assert self.proc.returncode == 0, err[-2000:]
        assert f"summary: {self.summary}" in out
        assert not self.link.exists()  # its link goes with it
        data: dict[str, Any] = json.loads(self.summary.read_text())
        return data


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_world(tmp_path: Path, *extra: str) -> World:
    """`uamflight sitl serve EXTRA` on a free port, once it printed where it is."""
    port, link, summary = free_udp_port(), tmp_path / "servos", tmp_path / "world.json"
    args = ["--mavlink-port", str(port), "--servo-link", str(link), "--summary", str(summary), *extra]
    proc = subprocess.Popen(
        [*UAMFLIGHT, "sitl", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    banner: list[str] = []
    end = time.monotonic() + 60.0
    while not any(line.startswith("roof probing start") for line in banner):
        line = proc.stdout.readline()
        assert line or proc.poll() is None, f"sitl serve ended: {proc.stderr.read() if proc.stderr else ''}"
        assert time.monotonic() < end, banner
        banner.append(line.strip())
    return World(proc, port, link, summary, banner)


def app_config(tmp_path: Path, w: World) -> Path:
    """config/sitl-wire.yaml as shipped, with the world's port and link, a free Zenoh port, logs in tmp."""
    data = yaml.safe_load((CONFIG_DIR / "sitl-wire.yaml").read_text())
    data["flight"]["url"] = f"udpin://127.0.0.1:{w.port}"
    data["arms"]["port"] = str(w.link)
    data["telemetry"]["listen"] = [f"tcp/127.0.0.1:{_free_tcp_port()}"]
    data["log_dir"] = str(tmp_path / "logs")
    data["vehicle_file"] = str(CONFIG_DIR / data["vehicle_file"])
    data["mission_file"] = str(CONFIG_DIR / data["mission_file"])
    path = tmp_path / "sitl-wire.yaml"
    path.write_text(yaml.safe_dump(data))
    return path
