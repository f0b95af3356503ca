"""The seed system's options of our pipeline (issue 16 item 2): its yaw-only planner, the residual EWMA,
the 25 Hz joint state. Each default leaves today's behaviour; each option does what the seed did."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.config.mission import DetectorConfig, LocalizationConfig
from uamflight.model.contact import ResidualEwma
from uamflight.model.frames import euler_to_matrix
from uamflight.model.pipeline import ContactPipeline
from uamflight.model.registration import estimate_plane, yaw_only_points

Vec3f = tuple[float, float, float]


def _v(a: np.ndarray) -> Vec3f:
    return (float(a[0]), float(a[1]), float(a[2]))


# --- the planner -------------------------------------------------------------------------------------


def test_yaw_only_planner_is_the_seeds_formula_on_a_hand_computed_case() -> None:
    # Body points 0.6 m apart in y, the right one 0.2 m lower (FRD: +z down). By hand, the seed's
    # n_b = (p2 - p1) x (1, 0, 0) = (0, 0.6, 0.2) x (1, 0, 0) = (0, 0.2, -0.6): incline atan(0.2 / 0.6)
    # = 18.435 deg, downhill along body +y. Turned by yaw 30 deg: downhill heading 90 + 30 = 120 deg.
    p1, p2 = (0.0, -0.3, 0.6), (0.0, 0.3, 0.8)
    yaw = math.radians(30.0)
    pos = (1.0, 2.0, -1.5)
    r = 0.02
    plane = estimate_plane(
        [(9.0, 9.0, 9.0), (-9.0, 4.0, 0.0)],  # world points: ignored in this frame
        [r, r],
        (0.0, 1.0, 0.0),  # the attitude's body x: ignored too
        frame="yaw_only_body_points",
        body_points_m=[p1, p2],
        plan_pos_ned_m=pos,
        plan_yaw_rad=yaw,
    )
    assert plane.incline_deg == pytest.approx(math.degrees(math.atan(0.2 / 0.6)), abs=1e-9)
    assert plane.downhill_heading_deg == pytest.approx(120.0, abs=1e-9)
    n_b = np.array([0.0, 0.2, -0.6]) / math.hypot(0.2, 0.6)
    c, s = math.cos(yaw), math.sin(yaw)
    n_w = np.array([c * n_b[0] - s * n_b[1], s * n_b[0] + c * n_b[1], n_b[2]])
    assert plane.normal == pytest.approx(tuple(n_w), abs=1e-12)
    # Centroid: the planning position plus the yaw-turned mean body point, one tip radius down the normal.
    mid_b = (0.0, 0.0, 0.7)
    mid_w = np.array(pos) + np.array([c * mid_b[0] - s * mid_b[1], s * mid_b[0] + c * mid_b[1], mid_b[2]])
    assert plane.centroid_ned_m == pytest.approx(tuple(mid_w - r * n_w), abs=1e-12)


def _contacts_on_roof(
    incline_deg: float, rolls_deg: tuple[float, float], heave_m: float = 0.0
) -> tuple[list[Vec3f], list[Vec3f]]:
    """Two contacts on a roof falling toward east (+y), one per side, taken at two vehicle poses rolled
    by `rolls_deg`, the second `heave_m` lower: (world points, body points)."""
    t = math.tan(math.radians(incline_deg))
    world, body = [], []
    for (y, roll), dz in zip(((-0.3, rolls_deg[0]), (0.3, rolls_deg[1])), (0.0, heave_m), strict=True):
        pos = np.array([0.0, 0.0, -1.0 + dz])
        p_w = np.array([0.05, y, y * t])  # on the roof z = y tan(incline)
        R = euler_to_matrix(math.radians(roll), 0.0, 0.0)
        world.append(_v(p_w))
        body.append(_v(R.T @ (p_w - pos)))
    return world, body


def _incline(world: list[Vec3f], body: list[Vec3f], frame: str) -> float:
    return estimate_plane(
        world,
        [0.02, 0.02],
        (1.0, 0.0, 0.0),
        frame=frame,  # type: ignore[arg-type]
        body_points_m=body,
        plan_pos_ned_m=(0.0, 0.0, -1.0),
        plan_yaw_rad=0.0,
    ).incline_deg


@pytest.mark.parametrize("incline", [11.3, 20.6, 30.5])
def test_yaw_only_planner_takes_the_body_roll_for_the_roof(incline: float) -> None:
    # The same roll at both contacts turns both body points about x: exactly that much off (the notes'
    # -(phi1 + phi2) / 2, notes/hardware-errors.md 0.2). Two different rolls, to first order (my derivation:
    # y_b = y + phi z, z_b = z - phi y per point, the two points b apart in y at mean body depth h):
    # error = -(phi1 + phi2) / 2 - sin(a) cos(a) (phi2 - phi1) h / b. Our planner, from the full pose of
    # each contact, is exact in every case.
    a = math.radians(incline)
    for rolls in ((2.0, 2.0), (-1.5, -1.5), (1.0, 3.0), (-2.0, 0.5), (0.0, 2.5)):
        world, body = _contacts_on_roof(incline, rolls)
        assert _incline(world, body, "world_points") == pytest.approx(incline, abs=1e-9)
        err = _incline(world, body, "yaw_only_body_points") - incline
        h = (body[0][2] + body[1][2]) / 2
        b = math.dist(world[0][:2], world[1][:2])
        first_order = -(rolls[0] + rolls[1]) / 2 - math.sin(a) * math.cos(a) * (rolls[1] - rolls[0]) * h / b
        tol = 1e-9 if rolls[0] == rolls[1] else 0.1  # second order: below 0.1 deg for rolls up to 3 deg
        assert err == pytest.approx(first_order, abs=tol), rolls
    # Level vehicle: the two planners agree.
    world, body = _contacts_on_roof(incline, (0.0, 0.0))
    assert _incline(world, body, "yaw_only_body_points") == pytest.approx(incline, abs=1e-9)


def test_yaw_only_planner_takes_the_vehicle_heave_between_contacts_for_the_roof() -> None:
    # The second contact with the vehicle 0.1 m lower (one search step): the body points see a roof
    # 0.1 m less steep over b = 0.6 m; by hand atan((0.6 tan 20.6 - 0.1) / 0.6) = 11.3 deg.
    world, body = _contacts_on_roof(20.6, (0.0, 0.0), heave_m=0.1)
    expected = math.degrees(math.atan((0.6 * math.tan(math.radians(20.6)) - 0.1) / 0.6))
    assert _incline(world, body, "yaw_only_body_points") == pytest.approx(expected, abs=1e-9)
    assert _incline(world, body, "world_points") == pytest.approx(20.6, abs=1e-9)


def test_yaw_only_points_turn_by_the_yaw_only() -> None:
    got = yaw_only_points([(1.0, 0.0, 0.5)], (1.0, 1.0, -2.0), math.pi / 2)
    assert got[0] == pytest.approx((1.0, 2.0, -1.5), abs=1e-12)


# --- the residual EWMA -------------------------------------------------------------------------------


def test_ewma_config_is_bounded_and_off_by_default() -> None:
    assert DetectorConfig().ewma_alpha == 0.0 and DetectorConfig().ewma_time_constant_s == 0.0
    seed = DetectorConfig(ewma_alpha=0.15, ewma_rate_hz=100.0)
    assert seed.ewma_time_constant_s == pytest.approx(-0.01 / math.log(0.85))  # 61.5 ms
    assert DetectorConfig(ewma_alpha=1.0).ewma_time_constant_s == 0.0  # a weight of 1 is no filter
    for bad in ({"ewma_alpha": -0.1}, {"ewma_alpha": 1.5}, {"ewma_rate_hz": 0.0}, {"ewma_extra": 1}):
        with pytest.raises(ValidationError):
            DetectorConfig.model_validate(bad)


def test_ewma_at_its_own_rate_is_the_seeds_recursion_and_rate_independent_in_time() -> None:
    tc = DetectorConfig(ewma_alpha=0.15, ewma_rate_hz=100.0).ewma_time_constant_s
    f = ResidualEwma(tc, max_gap_s=0.1)
    assert f.update(0.0, (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)  # the first sample starts it
    for k in range(1, 11):  # a unit step on x, -2 on z, sampled at 100 Hz: e_k = 1 - 0.85^k
        x, y, z = f.update(0.01 * k, (1.0, 0.0, -2.0))
        assert x == pytest.approx(1.0 - 0.85**k, abs=1e-12)
        assert z == pytest.approx(-2.0 * (1.0 - 0.85**k), abs=1e-12) and y == 0.0
    g = ResidualEwma(tc, max_gap_s=0.1)  # the same step at 250 Hz: the same value at the same time
    g.update(0.0, (0.0, 0.0, 0.0))
    for k in range(1, 26):
        xg = g.update(0.004 * k, (1.0, 0.0, 0.0))[0]
    assert xg == pytest.approx(1.0 - 0.85**10, abs=1e-12)
    assert g.update(0.25, (5.0, 5.0, 5.0)) == (5.0, 5.0, 5.0)  # a gap beyond max_gap_s restarts it
    assert math.isnan(g.update(0.254, (math.nan, 0.0, 0.0))[0])  # passed on, the detector skips it
    assert g.update(0.258, (5.0, 5.0, 5.0)) == (5.0, 5.0, 5.0)  # and not kept


def _gyro_run(pipe: ContactPipeline) -> list[Vec3f]:
    pipe.set_motors(0.0, (0.55, 0.55, 0.55, 0.55))
    rng = np.random.default_rng(4)
    out = []
    for k in range(400):
        w = rng.normal(0.0, 0.05, 3)
        out.append(pipe.on_gyro(0.004 * k, float(w[0]), float(w[1]), float(w[2]))[1])
    return out


def test_pipeline_ewma_filters_the_observer_output_and_is_absent_when_off(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    off = ContactPipeline(vehicle, mission)
    assert off.ewma is None and off._observe == off.observer.update  # the hot path as it was
    det = mission.detector.model_copy(update={"ewma_alpha": 0.15})
    on = ContactPipeline(vehicle, mission.model_copy(update={"detector": det}))
    raw, smoothed = _gyro_run(off), _gyro_run(on)
    ref = ResidualEwma(det.ewma_time_constant_s, mission.observer.max_gap_s)
    expected = [ref.update(0.004 * k, tau) for k, tau in enumerate(raw)]
    np.testing.assert_allclose(np.array(smoothed), np.array(expected), rtol=0.0, atol=1e-12)
    assert np.std(np.array(smoothed)[50:, 0]) < 0.8 * np.std(np.array(raw)[50:, 0])


# --- the joint-state rate ----------------------------------------------------------------------------


def test_joint_state_rate_is_bounded_and_every_sample_by_default() -> None:
    assert LocalizationConfig().joint_state_rate_hz is None
    for bad in (0.0, -25.0, 5000.0):
        with pytest.raises(ValidationError):
            LocalizationConfig(joint_state_rate_hz=bad)


def _taken(pipe: ContactPipeline, times: list[float]) -> list[float]:
    q, z = (0.5, 0.0, 1.0), (0.0, 0.0, 0.0)
    return [t for t in times if pipe.set_arms(t, q, z, q, z)]


def test_joint_samples_are_decimated_to_the_configured_rate(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    times = [round(0.01 * k, 6) for k in range(0, 21)]  # 100 Hz for 0.2 s
    assert _taken(ContactPipeline(vehicle, mission), times) == times
    loc = mission.localization.model_copy(update={"joint_state_rate_hz": 25.0})
    pipe = ContactPipeline(vehicle, mission.model_copy(update={"localization": loc}))
    assert _taken(pipe, times) == [0.0, 0.04, 0.08, 0.12, 0.16, 0.2]
    # Jittered samples keep the 40 ms grid (first sample at or after each mark); a gap restarts it.
    assert _taken(pipe, [0.205, 0.239, 0.241, 0.279, 0.2805, 0.5, 0.52, 0.541]) == [0.241, 0.2805, 0.5, 0.541]
    # The dropped samples do not reach the observer (its CoM from the arms stays the taken sample's).
    assert pipe.set_arms(1.0, (0.1, 0.0, 1.0), (0.0, 0.0, 0.0), (-0.1, 0.0, -1.0), (0.0, 0.0, 0.0))
    com = pipe.observer._c
    assert not pipe.set_arms(1.01, (1.2, 0.3, 0.2), (0.0, 0.0, 0.0), (-1.2, 0.3, -0.2), (0.0, 0.0, 0.0))
    assert pipe.observer._c == com
    assert pipe.set_arms(1.04, (1.2, 0.3, 0.2), (0.0, 0.0, 0.0), (-1.2, 0.3, -0.2), (0.0, 0.0, 0.0))
    assert pipe.observer._c != com
