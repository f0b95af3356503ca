"""`uamflight run` (the service's entry point) with the sim backends: a whole mission, and crash recovery."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _config(tmp_path: Path) -> Path:
    cfg = tmp_path / "app.yaml"
    cfg.write_text(
        f"vehicle_id: t1\nvehicle_file: {ROOT / 'config/vehicle.yaml'}\n"
        f"mission_file: {ROOT / 'config/mission.yaml'}\nflight: {{type: sim}}\narms: {{type: sim}}\n"
        f"log_dir: {tmp_path / 'logs'}\n"
    )
    return cfg


def _run(*args: str, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uamflight.cli", "run", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


@pytest.mark.sitl
@pytest.mark.slow
def test_run_flies_the_mission_and_clears_its_marker(tmp_path: Path) -> None:
    state = tmp_path / "state"
    r = _run("--config", str(_config(tmp_path)), "--state-dir", str(state))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "mission landed" in r.stderr
    assert not (state / "mission-active").exists()  # an orderly end
    logs = list((tmp_path / "logs").glob("flight-*.mcap"))
    assert len(logs) == 1 and logs[0].stat().st_size > 10_000


@pytest.mark.sitl
def test_after_a_crash_it_never_starts_a_new_mission(tmp_path: Path) -> None:
    state = tmp_path / "state"
    state.mkdir()
    (state / "mission-active").write_text("pid 1\n")  # left by a run that was killed
    r = _run("--config", str(_config(tmp_path)), "--state-dir", str(state), timeout_s=60)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "did not end cleanly" in r.stderr
    assert "preflight" not in r.stderr and "takeoff" not in r.stderr  # no mission phase ran
    assert not (state / "mission-active").exists()


def test_bad_config_is_a_usage_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("flight: {type: warp}\n")
    r = _run("--config", str(bad), timeout_s=60)
    assert r.returncode == 2, r.stderr
    assert "flight" in r.stderr
