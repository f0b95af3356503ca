"""`uamflight sitl serve` as a subprocess for the drone-path tests (uamflight_sim.wire.served), with the
checks every test makes of how it ends."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from uamflight_sim.wire.served import UAMFLIGHT, ServedWorld, start_served_world, wire_app_config

__all__ = ["UAMFLIGHT", "World", "app_config", "start_world"]


class World(ServedWorld):
    def stop(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """SIGTERM, exit 0, its link gone, and the summary it wrote."""
        data = super().stop(timeout_s)
        assert f"summary: {self.summary}" in data["_stdout"]
        assert not self.link.exists()  # its link goes with it
        return data


def start_world(tmp_path: Path, *extra: str) -> World:
    w = start_served_world(tmp_path, *extra)
    return World(w.proc, w.port, w.link, w.summary, w.banner)


def app_config(tmp_path: Path, w: World) -> Path:
    """config/sitl-wire.yaml as shipped, with the world's port and link, a free Zenoh port, logs in tmp."""
    return wire_app_config(tmp_path, w, log_dir=tmp_path / "logs")
