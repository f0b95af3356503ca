"""Real Zenoh sessions on loopback, multicast scouting off, a fresh random high port per test."""

from __future__ import annotations

import random
import socket
from dataclasses import dataclass
from pathlib import Path

import pytest

from uamflight.config.app import TelemetryConfig
from uamflight.telemetry.ground import GroundStationConfig

GS_ID = "gs1"
GS_TOKEN = "0123456789abcdef-good-token"


def _free_port() -> int:
    for _ in range(50):
        port = random.randint(20000, 60000)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free port")


@dataclass
class Loopback:
    endpoint: str
    vehicle: TelemetryConfig
    tmp: Path

    def ground(self, **kw: object) -> GroundStationConfig:
        base: dict[str, object] = {"connect": (self.endpoint,), "ground_station_id": GS_ID, "token": GS_TOKEN}
        base.update(kw)
        return GroundStationConfig.model_validate(base)


@pytest.fixture
def loopback(tmp_path: Path) -> Loopback:
    stations = tmp_path / "ground_stations.txt"
    stations.write_text(f"# id:token\n{GS_ID}:{GS_TOKEN}\n")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    cfg = TelemetryConfig(enabled=True, listen=(endpoint,), ground_stations_file=str(stations))
    return Loopback(endpoint, cfg, tmp_path)
