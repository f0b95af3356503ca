"""config/seed-baseline.yaml (the seed system as options of our pipeline) and the planner frame option
reaching the mission's plan phase."""

from __future__ import annotations

import math
from typing import Any

import pytest

from tests.fakes import FakeWorld
from uamflight.config import CONFIG_DIR, MissionConfig, VehicleConfig, load_mission
from uamflight.mission import phases
from uamflight.mission.result import ContactRecord
from uamflight.mission.runner import Mission

# The keys the seed baseline changes, and to what (documented in the file, "SEED:").
SEED_KEYS: dict[str, Any] = {
    "approach.above_roof_m": 0.35,
    "approach.arms_out": "before_crossing",
    "probing.mirror_left": False,
    "probing.speed_m_s": 0.05,
    "probing.arm_move_speed_rad_s": 0.5,
    "probing.start_body_m": {"right": (0.0, 0.415, 0.193), "left": (0.0, -0.457, 0.018)},
    "probing.confirm_s": 0.0,
    "after_contact.raise_arm_m": 0.05,
    "probing.blocked_lag_m": 0.0,
    "mode_3d.enabled": "off",
    "detector.threshold_nm": 0.75,
    "detector.ewma_alpha": 0.15,
    "detector.ewma_rate_hz": 100.0,
    "localization.joint_state_rate_hz": 25.0,
    "surface.planner_frame": "yaw_only_body_points",
    "landing.max_incline_ci95_deg": None,
    "probing.refine_to_ci95_deg": None,
    "surface.level_from_ground": False,
}


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and not (v and all(k2 in ("right", "left") for k2 in v)):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def test_seed_baseline_validates_and_differs_from_mission_yaml_only_in_the_seed_keys() -> None:
    ours = _flat(load_mission(CONFIG_DIR / "mission.yaml").model_dump())
    seed = _flat(load_mission(CONFIG_DIR / "seed-baseline.yaml").model_dump())
    assert ours.keys() == seed.keys()
    changed = {k for k in ours if ours[k] != seed[k]}
    assert changed <= SEED_KEYS.keys()
    assert {k: seed[k] for k in SEED_KEYS} == SEED_KEYS
    # The text says which keys they are: each changed key's line carries "SEED:".
    text = (CONFIG_DIR / "seed-baseline.yaml").read_text()
    for key in SEED_KEYS:
        leaf = key.rsplit(".", 1)[1]
        assert any(line.strip().startswith(f"{leaf}:") and "SEED:" in line for line in text.splitlines()), key


def test_mission_yaml_keeps_todays_behaviour_for_every_new_option(mission: MissionConfig) -> None:
    assert mission.detector.ewma_alpha == 0.0
    assert mission.localization.joint_state_rate_hz is None
    assert mission.surface.planner_frame == "world_points"
    assert MissionConfig().model_dump() == MissionConfig.model_validate({}).model_dump()


def _contact(arm: str, world: tuple[float, float, float], body: tuple[float, float, float]) -> ContactRecord:
    return ContactRecord(arm, 1.0, 0.9, world, body, (0.8, 0.0, 0.0), 5.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("frame", ["world_points", "yaw_only_body_points"])
def test_plan_phase_fits_the_plane_in_the_configured_frame(
    vehicle: VehicleConfig, mission: MissionConfig, frame: str
) -> None:
    surface = mission.surface.model_copy(update={"planner_frame": frame})
    cfg = mission.model_copy(update={"surface": surface})
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, cfg)
    w.flight.put_in_air((1.0, 0.0, -1.5))
    w.flight.yaw_rad = math.radians(90.0)  # nose east
    # World points of a 20 deg roof falling north (on the left of a vehicle facing east); the body points
    # (the vehicle 0.1 m lower at the second contact) say 10 deg: each planner takes its own.
    b = 0.6
    dz_world, dz_body = b * math.tan(math.radians(20.0)), b * math.tan(math.radians(10.0))
    m.record.result.contacts[:] = [
        _contact("right", (0.7, 0.0, -0.8 - dz_world), (0.0, 0.3, 0.7)),
        _contact("left", (1.3, 0.0, -0.8), (0.0, -0.3, 0.7 + dz_body)),
    ]
    plane = phases.estimate_plane(m.io, m.record, vehicle, cfg)
    assert plane.incline_deg == pytest.approx(20.0 if frame == "world_points" else 10.0, abs=1e-6)
    assert plane.downhill_heading_deg == pytest.approx(0.0, abs=1e-6)
