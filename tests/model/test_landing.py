"""Landing plan: the seed's slope-matching formula, IK and the pivot rule, the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uamflight.config import load_mission, load_vehicle
from uamflight.errors import LandingRefused
from uamflight.model.arm import forward_kinematics, pivots_separated, within_limits
from uamflight.model.frames import rot_z
from uamflight.model.landing import plan_landing
from uamflight.model.surface import Plane, fit_plane

VEHICLE = load_vehicle()
MISSION = load_mission()
LAND, SURF = MISSION.landing, MISSION.surface


def _roof(incline_deg: float, heading_deg: float = 90.0, centroid=(1.0, 0.5, -0.8)) -> Plane:  # type: ignore[no-untyped-def]
    a, h = math.radians(incline_deg), math.radians(heading_deg)
    n = np.array([math.sin(a) * math.cos(h), math.sin(a) * math.sin(h), -math.cos(a)])
    e1 = np.array([-math.sin(h), math.cos(h), 0.0])
    e2 = np.cross(e1, n)
    c = np.asarray(centroid)
    return fit_plane([c + 0.3 * e1, c - 0.3 * e1, c + 0.3 * e2, c - 0.3 * e2])


def _plane_distance(pl: Plane, p: np.ndarray) -> float:
    return float(np.asarray(pl.normal) @ (p - np.asarray(pl.centroid_ned_m)))


@pytest.mark.parametrize("incline", [11.3, 20.6, 30.5])
def test_paper_inclines_are_feasible_with_the_seed_formula(incline: float) -> None:
    plan = plan_landing(_roof(incline), VEHICLE, LAND, SURF, n_contacts=2)
    assert plan.ee_forward_used_m == 0.18
    z = 0.11 + (0.19 + 0.18) * math.tan(math.radians(incline))  # the seed planner's numbers
    assert plan.ee_body_m["right"] == pytest.approx((0.18, 0.45, z), abs=1e-12)
    assert plan.ee_body_m["left"] == pytest.approx((0.18, -0.45, z), abs=1e-12)
    for side in ("right", "left"):
        arm = VEHICLE.arms[side]
        assert within_limits(plan.q_rad[side], arm)
        np.testing.assert_allclose(forward_kinematics(plan.q_rad[side], arm), plan.ee_body_m[side], atol=1e-9)
    assert pivots_separated(plan.q_rad["right"][0], plan.q_rad["left"][0], VEHICLE.pivot_separation_min_rad)
    assert plan.incline_deg == pytest.approx(incline, abs=1e-9)


def test_flat_ground_falls_back_to_a_smaller_forward_offset() -> None:
    plan = plan_landing(_roof(0.0), VEHICLE, LAND, SURF, n_contacts=3)
    assert 0.05 <= plan.ee_forward_used_m < 0.18
    x = plan.ee_forward_used_m
    assert plan.ee_body_m["right"] == pytest.approx((x, 0.45, 0.11), abs=1e-12)
    # The configured x really is out of reach there (otherwise the fallback would be pointless).
    with pytest.raises(LandingRefused) as exc:
        plan_landing(_roof(0.0), VEHICLE, LAND.model_copy(update={"ee_forward_min_m": 0.18}), SURF, 3)
    assert exc.value.reason == "unreachable"
    assert plan.heading_deg == 0.0 and plan.yaw_rad == 0.0


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 34.0), st.floats(0.0, 359.9))
def test_feet_and_end_effectors_rest_on_the_plane(incline: float, heading: float) -> None:
    roof = _roof(incline, heading)
    plan = plan_landing(roof, VEHICLE, LAND, SURF, n_contacts=2)
    R = rot_z(plan.yaw_rad)  # level body
    p_b = np.asarray(plan.touchdown_ned_m)
    for foot in VEHICLE.landing_gear.feet_body_m:
        assert _plane_distance(roof, p_b + R @ np.asarray(foot)) == pytest.approx(0.0, abs=1e-9)
    for side in ("right", "left"):
        ee_w = p_b + R @ np.asarray(plan.ee_body_m[side])
        assert _plane_distance(roof, ee_w) == pytest.approx(0.0, abs=1e-9)
    # Nose down the slope, approach straight above the centroid.
    if incline > 1e-6:
        assert math.degrees(plan.yaw_rad) % 360.0 == pytest.approx(roof.downhill_heading_deg, abs=1e-9)
    c = np.asarray(roof.centroid_ned_m)
    np.testing.assert_allclose(plan.approach_ned_m, c - [0.0, 0.0, LAND.approach_height_m], atol=1e-12)
    np.testing.assert_allclose(plan.touchdown_ned_m[:2], c[:2], atol=1e-12)


def test_uphill_heading_faces_the_other_way() -> None:
    cfg = LAND.model_copy(update={"heading": "uphill"})
    plan = plan_landing(_roof(11.3, 90.0), VEHICLE, cfg, SURF, 2)
    assert plan.heading_deg == pytest.approx(270.0)
    assert plan.yaw_rad == pytest.approx(-math.pi / 2)
    assert (
        plan.ee_body_m["right"][2] < VEHICLE.landing_gear.leg_height_m
    )  # end-effectors higher than the feet


def test_refusals_carry_their_reason() -> None:
    cases = [
        (lambda: plan_landing(_roof(45.0), VEHICLE, LAND, SURF, 3), "incline_too_steep"),
        (lambda: plan_landing(_roof(10.0), VEHICLE, LAND, SURF, 1), "too_few_contacts"),
        (
            lambda: plan_landing(
                fit_plane([(0, 0, 0), (1, 0, 0.05), (0, 1, 0.05), (1, 1, 0.2)]), VEHICLE, LAND, SURF, 4
            ),
            "residual_too_high",
        ),
        (
            lambda: plan_landing(
                _roof(20.0), VEHICLE, LAND.model_copy(update={"ee_lateral_m": 1.4}), SURF, 2
            ),
            "unreachable",
        ),
    ]
    for call, reason in cases:
        with pytest.raises(LandingRefused) as exc:
            call()
        assert exc.value.reason == reason
        assert str(exc.value)  # a message a person can read
