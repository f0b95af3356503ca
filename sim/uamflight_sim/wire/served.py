"""`uamflight sitl serve` as a child process, and the shipped wire config pointed at it.

For whatever runs `uamflight run` against the wire world from outside (the drone-path tests, `uamflight
bench app`): the world on a free UDP port with its servo link in a directory of the caller's, and
config/sitl-wire.yaml with that port, that link, a free Zenoh port and the caller's log directory.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uamflight.config import CONFIG_DIR
from uamflight_sim.wire.process import BridgeError, free_tcp_port, free_udp_port

UAMFLIGHT = [sys.executable, "-m", "uamflight.cli"]
READY_LINE = "roof probing start"  # the last line `sitl serve` prints before it serves


@dataclass
class ServedWorld:
    proc: subprocess.Popen[str]
    port: int
    link: Path
    summary: Path
    banner: list[str]

    def stop(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """SIGTERM, and the summary it wrote; BridgeError if it did not end cleanly."""
        self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=timeout_s)
        if self.proc.returncode != 0 or not self.summary.exists():
            raise BridgeError(f"sitl serve ended with {self.proc.returncode}: {err[-2000:]}")
        data: dict[str, Any] = json.loads(self.summary.read_text())
        data["_stdout"] = out
        return data

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


def start_served_world(directory: Path, *extra: str, ready_timeout_s: float = 60.0) -> ServedWorld:
    """`uamflight sitl serve EXTRA` on a free port, returned once it printed where it is."""
    port, link, summary = free_udp_port(), directory / "servos", directory / "world.json"
    args = ["--mavlink-port", str(port), "--servo-link", str(link), "--summary", str(summary), *extra]
    proc = subprocess.Popen(
        [*UAMFLIGHT, "sitl", "serve", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    banner: list[str] = []
    end = time.monotonic() + ready_timeout_s
    while not any(line.startswith(READY_LINE) for line in banner):
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise BridgeError(f"sitl serve ended: {proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() > end:
            proc.kill()
            raise BridgeError(f"sitl serve not ready in {ready_timeout_s:g} s: {banner}")
        banner.append(line.strip())
    return ServedWorld(proc, port, link, summary, banner)


def wire_app_config(
    directory: Path,
    world: ServedWorld,
    *,
    log_dir: Path | None,
    telemetry: bool = True,
    flight: dict[str, object] | None = None,
    app: dict[str, object] | None = None,
) -> Path:
    """config/sitl-wire.yaml as shipped, on `world`'s port and link, a free Zenoh port, `log_dir` (None:
    no flight log), `flight` over its flight section and `app` over its top level, written into
    `directory`."""
    data = yaml.safe_load((CONFIG_DIR / "sitl-wire.yaml").read_text())
    data["flight"]["url"] = f"udpin://127.0.0.1:{world.port}"  # unless `flight` names another (a relay's)
    data["flight"].update(flight or {})
    data["arms"]["port"] = str(world.link)
    data["telemetry"]["enabled"] = telemetry
    data["telemetry"]["listen"] = [f"tcp/127.0.0.1:{free_tcp_port()}"]
    data["log_dir"] = None if log_dir is None else str(log_dir)
    data["vehicle_file"] = str(CONFIG_DIR / data["vehicle_file"])
    data["mission_file"] = str(CONFIG_DIR / data["mission_file"])
    data.update(app or {})
    path = directory / "sitl-wire.yaml"
    path.write_text(yaml.safe_dump(data))
    return path
