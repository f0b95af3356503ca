"""The servo-load contact channel in the PyBullet world on the hardware profile (issue #18): it finds the
roof beside the torque channel, reports how soon and how hard, and each channel alone still lands."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from uamflight_sim.inprocess.run import run_sim

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

SCHEMA = json.loads((Path(__file__).parents[2] / "docs" / "sim-summary.schema.json").read_text())


def test_the_load_channel_finds_contacts_and_reports_latency_and_force() -> None:
    # At 0.1 m/s strokes: at 0.15 m/s the torque residual builds faster and takes all four touches of this
    # seed first (the load channel's share over paper-hardware: docs/sensing.md).
    s = run_sim(scenario="hardware", seed=3, mission_overrides={"probing.speed_m_s": 0.1}).summary
    jsonschema.validate(s, SCHEMA)
    assert s["landed"] and s["false_contacts"] == 0, s
    assert abs(s["incline_error_deg"]) < 1.5
    load = [c for c in s["contacts"] if c["method"] == "load"]
    assert load, s["contacts"]
    for c in load:
        assert c["confirmed_by"] == "load" and c["confirmed_t_s"] > c["t_s"]
        assert 0.0 <= c["detection_latency_s"] < 1.0
        assert c["force_at_detection_n"] is not None and c["force_at_detection_n"] < 3.0
        assert c["force_estimate_n"] >= 0.3  # the channel's threshold
    assert 60.0 < s["flight_time_s"] < s["sim_time_s"]


def test_the_torque_channel_alone_still_lands() -> None:
    s = run_sim(scenario="hardware", seed=3, mission_overrides={"load_detector.enabled": False}).summary
    assert s["landed"] and s["false_contacts"] == 0, s
    assert {c["method"] for c in s["contacts"]} <= {"torque", "blocked"}
    assert all(c["force_estimate_n"] is None for c in s["contacts"])


def test_a_silent_gyro_leaves_the_load_and_blocked_channels_to_land() -> None:
    """The companion's gyro stream stops at 20 s, before the first touch (a gyro fault; the autopilot flies
    on its own IMU): no torque channel. The load channel's pose came with the gyro samples; frozen at 20 s,
    it placed a contact with that pose and the plane came out 85 deg (refused, flown home). Now the pose
    comes with each bus sample while the gyro is silent."""
    from uamflight_sim.inprocess.run import build_scenario
    from uamflight_sim.scenario import Scenario

    sc = build_scenario("hardware", None, None, 3)
    faults = {**sc.faults.model_dump(), "gyro": {"silent_from_s": 20.0}}
    s = run_sim(scenario=Scenario.model_validate({**sc.model_dump(), "faults": faults})).summary
    assert s["landed"] and s["false_contacts"] == 0, s
    assert abs(s["incline_error_deg"]) < 3.0, s
    assert s["contacts"] and all(c["method"] in ("load", "blocked") for c in s["contacts"]), s["contacts"]
    assert any(c["method"] == "load" for c in s["contacts"]), s["contacts"]
