"""The landing waits for confidence (SITL, hardware profile): an unsure plane is refined with contacts
spread along the body x axis, the flight log replays to the same plane, and a plane that stays unsure is
refused (plane_uncertain) with a flight home."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from uamflight.config import load_mission, load_vehicle
from uamflight.config.loader import read_yaml
from uamflight.telemetry.replay_exact import replay_exact
from uamflight_sim.inprocess.run import RunOptions, run_sim
from uamflight_sim.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.slow]
CONFIG = Path(__file__).resolve().parents[2] / "config"


def _mission(tmp_path: Path, **changes: dict[str, Any]) -> Path:
    data, _ = read_yaml(CONFIG / "mission.yaml")
    for section, values in changes.items():
        data[section].update(values)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _rough_roof() -> Any:
    """The typical-hardware profile on a trapezoidal sheet roof turned 60 deg from the nose."""
    sc = load_scenario("hardware")
    roof = sc.roof.model_copy(
        update={
            "incline_deg": 15.0,
            "heading_deg": 60.0,
            "profile": sc.roof.profile.model_copy(update={"kind": "trapezoidal"}),
        }
    )
    return sc.model_copy(update={"roof": roof, "seed": 7})


def test_an_unsure_plane_is_refined_and_the_log_replays_to_the_same_plane(tmp_path: Path) -> None:
    mission = CONFIG / "mission.yaml"  # it takes the level from the pad: the log must carry it too
    mcap = tmp_path / "flight.mcap"
    s = run_sim(scenario=_rough_roof(), mission_path=mission, options=RunOptions(mcap_path=mcap)).summary
    assert s["landed"], s
    cfg = load_mission(mission)
    n = len(s["contacts"])
    assert 3 < n <= cfg.probing.max_contacts
    assert s["incline_ci95_deg"] <= cfg.landing.max_incline_ci95_deg
    assert n == cfg.probing.max_contacts or s["incline_ci95_deg"] <= cfg.probing.refine_to_ci95_deg
    # (whether the true incline lies inside is a campaign's statistic: docs/accuracy.md, coverage)
    # Spread: the refining contacts are at body-x shifts the first three did not use.
    xs = sorted({round(c["point_world_m"][0], 1) for c in s["contacts"]})
    assert len(xs) >= 2
    assert s["plane_points"] == n - sum(c["outlier_distance_m"] is not None for c in s["contacts"])
    out = replay_exact(mcap, load_vehicle(), cfg)
    assert [(c["arm"], c["t_s"]) for c in out["contacts"]] == [(c["arm"], c["t_s"]) for c in s["contacts"]]
    assert out["surface"]["incline_deg"] == pytest.approx(s["estimated_incline_deg"], abs=1e-9)
    assert out["surface"]["heading_deg"] == pytest.approx(s["estimated_roof_heading_deg"], abs=1e-9)
    assert out["surface"]["n_points"] == s["plane_points"]


def test_a_plane_that_stays_unsure_is_refused_and_the_vehicle_flies_home(tmp_path: Path) -> None:
    mission = _mission(
        tmp_path,
        landing={"max_incline_ci95_deg": 0.3},
        probing={"max_contacts": 4, "refine_to_ci95_deg": None},
    )
    s = run_sim(scenario="hardware", mission_path=mission).summary
    assert s["outcome"] == "aborted" and s["reason"] == "plane_uncertain", s
    assert len(s["contacts"]) == 4
    assert s["incline_ci95_deg"] > 0.3 and "wider than landing.max_incline_ci95_deg" in s["message"]
    assert s["disarmed"] and not s["landed"]
    assert abs(s["final_pos_ned_m"][0]) < 0.3 and abs(s["final_pos_ned_m"][1]) < 0.3  # home
