"""Where the SITL puts the probing start: the scenario's own, else the mission's height above the roof."""

from __future__ import annotations

import pytest

from uamflight.config import CONFIG_DIR, MissionConfig, load_mission
from uamflight_sim.inprocess.sitl import mission_for
from uamflight_sim.scenario import Scenario


def test_the_start_is_the_missions_height_above_the_roofs_centre(mission: MissionConfig) -> None:
    sc = Scenario.model_validate({"roof": {"incline_deg": 20.6, "center_ned_m": [2.0, 0.5, -0.8]}})
    ours = mission_for(sc, mission, None).approach.probe_start_ned_m
    assert ours == pytest.approx((2.0, 0.5, -0.8 - mission.approach.above_roof_m))
    seed = load_mission(CONFIG_DIR / "seed-baseline.yaml")
    assert seed.approach.above_roof_m != mission.approach.above_roof_m
    assert mission_for(sc, seed, None).approach.probe_start_ned_m == pytest.approx((2.0, 0.5, -1.15))


def test_a_scenarios_own_start_wins_over_the_missions_height(mission: MissionConfig) -> None:
    sc = Scenario.model_validate({"probe_start_ned_m": [1.0, 0.0, -1.9]})
    seed = load_mission(CONFIG_DIR / "seed-baseline.yaml")
    for cfg in (mission, seed):
        assert mission_for(sc, cfg, None).approach.probe_start_ned_m == (1.0, 0.0, -1.9)
