"""The whole mission end to end in the PyBullet world (the issue's acceptance), on sim time."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from uamflight_sim.inprocess.run import run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

SCHEMA = json.loads((Path(__file__).parents[2] / "docs" / "sim-summary.schema.json").read_text())


# The README's incline target, <= 0.5 deg (the paper: 2.87 deg). A run is deterministic for its seed; on
# b0ce813 these measure 0.16 (11.3), 0.08 (20.6), 0.11 (30.5) and -0.16 deg (flat), and the paper campaign
# with mismatch max 0.18: about 3x margin for a change of the flight that moves the estimate, while a
# wrong-plane landing (~17 deg) or a drifting fit (> 0.5 deg) fails. The acceptance was 1.5 deg.
MAX_ABS_INCLINE_ERROR_DEG = 0.5


@pytest.mark.parametrize("slope", [11.3, 20.6, 30.5])
def test_paper_slopes_land_within_0_5_deg(slope: float) -> None:
    s = run_sim(slope_deg=slope, seed=1).summary
    assert s["landed"], s
    assert abs(s["incline_error_deg"]) <= MAX_ABS_INCLINE_ERROR_DEG, s
    assert s["false_contacts"] == 0
    assert s["final_tilt_deg"] < 5.0  # landed with a level body
    jsonschema.validate(s, SCHEMA)


def test_flat_roof_lands() -> None:
    s = run_sim(slope_deg=0.0, seed=2).summary
    assert s["landed"], s
    assert abs(s["incline_error_deg"]) <= MAX_ABS_INCLINE_ERROR_DEG, s
    jsonschema.validate(s, SCHEMA)


def test_too_steep_is_refused_and_lands_back() -> None:
    s = run_sim(slope_deg=45.0, seed=3).summary
    assert not s["landed"]
    assert s["outcome"] == "aborted" and s["reason"] == "incline_too_steep", s
    assert s["disarmed"]
    home = s["final_pos_ned_m"]
    assert abs(home[0]) < 0.3 and abs(home[1]) < 0.3 and home[2] > -0.3  # back on the take-off ground
    jsonschema.validate(s, SCHEMA)


def test_no_roof_aborts_with_reason() -> None:
    s = run_sim(scenario="no-roof", seed=4).summary
    assert s["outcome"] == "aborted" and s["reason"] == "no_roof", s
    assert s["disarmed"]
    jsonschema.validate(s, SCHEMA)


def test_rotated_roof_lands_in_3d_mode() -> None:
    s = run_sim(slope_deg=20.6, roof_heading_deg=130.0, mode_3d="on", seed=5).summary
    assert s["landed"], s
    assert s["mode_3d"]
    assert abs(s["heading_error_deg"]) <= 5.0, s
    jsonschema.validate(s, SCHEMA)


def test_deterministic_for_a_seed() -> None:
    a = run_sim(slope_deg=20.6, seed=7).summary
    b = run_sim(slope_deg=20.6, seed=7).summary
    for k in ("wall_time_s",):
        a.pop(k)
        b.pop(k)
    assert a == b


def test_cli_json_and_exit_codes(tmp_path: Path) -> None:
    exe = [sys.executable, "-m", "uamflight.cli"]
    out = subprocess.run(
        [*exe, "sim", "--slope", "20.6", "--seed", "1", "--json"], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    jsonschema.validate(json.loads(out.stdout), SCHEMA)
    bad = subprocess.run([*exe, "sim", "--slope", "-5"], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "--slope" in bad.stderr and "Traceback" not in bad.stderr


def test_a_run_as_a_service_flies_exactly_as_a_campaign_worker_does() -> None:
    """`uamflight sim` runs as a service (signals, sd_notify); a campaign worker does not. Lockstep makes
    a run depend on the order its tasks wake at equal sim times, so the two must have the same tasks: a
    campaign's failing run, re-flown with `uamflight sim --scenario`, is then the same flight. (It was
    not: randomized-hardware's random-088 aborted in the campaign and landed from the CLI.)"""
    from uamflight_sim.inprocess.run import RunOptions

    worker = run_sim(slope_deg=20.6, seed=4).summary
    service = run_sim(slope_deg=20.6, seed=4, options=RunOptions(service=True)).summary
    for s in (worker, service):
        s.pop("wall_time_s")
    assert service == worker
