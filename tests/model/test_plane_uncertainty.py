"""The plane's 95 % interval (model.plane_uncertainty) against a Monte-Carlo of its own error sources."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pytest

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.model.arm import forward_kinematics, inverse_kinematics
from uamflight.model.frames import FloatArray, euler_to_matrix, matrix_to_quat
from uamflight.model.plane_uncertainty import (
    ContactGeometry,
    PlaneInterval,
    Sources,
    contact_geometry,
    plane_interval,
)
from uamflight.model.registration import estimate_plane

Vec3 = tuple[float, float, float]
INCLINE_DEG = 20.0
YAW_RAD = math.radians(30.0)
ROLL_RAD, PITCH_RAD = math.radians(1.5), math.radians(-1.0)  # a hovering body is not exactly level
TYPICAL = Sources(
    joint_zero_rad=math.radians(1.0),
    joint_deflection_rad=math.radians(0.3),
    level_rad=math.radians(0.5),
    yaw_rad=math.radians(1.0),
    position_m=0.0015,
)


@dataclass(frozen=True)
class Touch:
    """One true contact: which arm, the vehicle position, the true joint angles."""

    arm: str
    pos_ned_m: Vec3
    q_rad: Vec3


def _touches(vehicle: VehicleConfig, mission: MissionConfig, layout: str) -> list[Touch]:
    """True contacts on a roof of INCLINE_DEG whose downhill is body +y (heading-aligned, yaw + 90 deg).

    The body points are chosen on the roof; the vehicle's small roll and pitch are in the true attitude.
    """
    R = euler_to_matrix(ROLL_RAD, PITCH_RAD, YAW_RAD)
    tan_a = math.tan(math.radians(INCLINE_DEG))
    down = np.array([math.cos(YAW_RAD + math.pi / 2), math.sin(YAW_RAD + math.pi / 2), 0.0])
    fwd = np.array([math.cos(YAW_RAD), math.sin(YAW_RAD), 0.0])

    def below_roof(w: FloatArray) -> float:  # NED z below the roof through the left point
        return float(w[2] - tan_a * (w @ down))

    left = (0.02, -0.40, 0.25)
    c = below_roof(R @ np.asarray(left))

    def on_roof(x_m: float, y_m: float) -> Vec3:
        """The body point (x, y, z) on the roof: z from a linear equation along the body z axis."""
        zb = (c - below_roof(R @ np.array([x_m, y_m, 0.0]))) / below_roof(R[:, 2])
        return (x_m, y_m, float(zb))

    body = {"left": left, "right": on_roof(0.02, 0.40)}

    def pos_on_roof(x_body_shift_m: float, down_shift_m: float) -> Vec3:
        p = fwd * x_body_shift_m + down * down_shift_m
        p[2] += down_shift_m * tan_a  # follow the roof down (NED z grows)
        return (float(p[0]), float(p[1]), float(p[2]))

    def q(side: str, point: Vec3 | None = None) -> Vec3:
        p = body[side] if point is None else point
        qq = inverse_kinematics(p, vehicle.arms[side], mission.probing.pose_q_rad[side])  # type: ignore[index]
        return (float(qq[0]), float(qq[1]), float(qq[2]))

    if layout == "two":
        return [Touch("right", (0.0, 0.0, 0.0), q("right")), Touch("left", (0.0, 0.0, 0.0), q("left"))]
    if layout == "three":  # the mission's 3-D mode: a body-x shift, then the first arm again
        return [
            Touch("right", (0.0, 0.0, 0.0), q("right")),
            Touch("left", (0.0, 0.0, 0.0), q("left")),
            Touch("right", pos_on_roof(0.25, 0.0), q("right")),
        ]
    if layout == "three_hover":  # three contacts from one hover, the third further forward
        return [
            Touch("right", (0.0, 0.0, 0.0), q("right")),
            Touch("left", (0.0, 0.0, 0.0), q("left")),
            Touch("right", (0.0, 0.0, 0.0), q("right", on_roof(0.2, 0.40))),
        ]
    if layout == "one_arm":  # one arm, one pose, the vehicle moved: a joint zero error is a translation
        return [
            Touch("right", (0.0, 0.0, 0.0), q("right")),
            Touch("right", pos_on_roof(0.25, 0.0), q("right")),
            Touch("right", pos_on_roof(0.0, 0.3), q("right")),
        ]
    raise ValueError(layout)


def _measure(
    vehicle: VehicleConfig,
    touches: Sequence[Touch],
    zero: dict[str, FloatArray],
    deflection: FloatArray,
    attitude: FloatArray,
    position: FloatArray,
) -> tuple[list[Vec3], list[Vec3], FloatArray, list[FloatArray]]:
    """What the app computes with these errors: world points, body points, body x axis, attitudes."""
    R = euler_to_matrix(ROLL_RAD + attitude[0], PITCH_RAD + attitude[1], YAW_RAD + attitude[2])
    pts: list[Vec3] = []
    body: list[Vec3] = []
    for i, t in enumerate(touches):
        q = np.asarray(t.q_rad) + zero[t.arm] + deflection[i]
        pb = forward_kinematics(q, vehicle.arms[t.arm])  # type: ignore[index]
        pw = np.asarray(t.pos_ned_m) + position[i] + R @ pb
        pts.append((float(pw[0]), float(pw[1]), float(pw[2])))
        body.append((float(pb[0]), float(pb[1]), float(pb[2])))
    return pts, body, R[:, 0].copy(), [R] * len(touches)


def _estimate(vehicle: VehicleConfig, touches: Sequence[Touch], *errs: object) -> tuple[float, float]:
    pts, _, axis, _ = _measure(vehicle, touches, *errs)  # type: ignore[arg-type]
    plane = estimate_plane(pts, [0.02] * len(pts), axis)
    return plane.incline_deg, plane.downhill_heading_deg


def _no_errors(touches: Sequence[Touch]) -> tuple[dict[str, FloatArray], FloatArray, FloatArray, FloatArray]:
    n = len(touches)
    return {"right": np.zeros(3), "left": np.zeros(3)}, np.zeros((n, 3)), np.zeros(3), np.zeros((n, 3))


def _interval(
    vehicle: VehicleConfig, touches: Sequence[Touch], src: Sources, keys: Sequence[str] | None = None
) -> PlaneInterval:
    """The model's interval for the error-free measurement; `keys` overrides the arm (correlation) keys."""
    pts, body, axis, Rs = _measure(vehicle, touches, *_no_errors(touches))
    geo: list[ContactGeometry] = []
    for i, t in enumerate(touches):
        key = t.arm if keys is None else keys[i]
        g = contact_geometry(key, pts[i], body[i], t.q_rad, matrix_to_quat(Rs[i]), vehicle.arms[t.arm])  # type: ignore[index]
        geo.append(g)
    return plane_interval(geo, (float(axis[0]), float(axis[1]), float(axis[2])), Rs[0], src)


def _monte_carlo(
    vehicle: VehicleConfig, touches: Sequence[Touch], src: Sources, n: int = 3000, seed: int = 1
) -> tuple[float, float]:
    """Std of incline and heading [deg] over n flights: one zero error per joint and one attitude error per
    flight, a deflection and a position error per contact, refitted with the mission's own code."""
    rng = np.random.default_rng(seed)
    k = len(touches)
    inc, head = [], []
    for _ in range(n):
        zero = {s: rng.normal(0.0, src.joint_zero_rad, 3) for s in ("right", "left")}
        defl = rng.normal(0.0, src.joint_deflection_rad, (k, 3))
        att = rng.normal(0.0, 1.0, 3) * np.array([src.level_rad, src.level_rad, src.yaw_rad])
        pos = rng.normal(0.0, src.position_m, (k, 3))
        i, h = _estimate(vehicle, touches, zero, defl, att, pos)
        inc.append(i)
        head.append(h)
    h_arr = np.asarray(head)
    h_arr = (h_arr - h_arr.mean() + 180.0) % 360.0 - 180.0
    return float(np.std(inc)), float(np.std(h_arr))


@pytest.mark.parametrize("layout", ["two", "three"])
def test_the_error_free_estimate_is_the_true_plane_and_its_interval_is_zero(
    vehicle: VehicleConfig, mission: MissionConfig, layout: str
) -> None:
    touches = _touches(vehicle, mission, layout)
    incline, _ = _estimate(vehicle, touches, *_no_errors(touches))
    assert incline == pytest.approx(INCLINE_DEG, abs=1e-6)
    ci = _interval(vehicle, touches, Sources())
    assert ci.incline_ci95_deg == pytest.approx(0.0, abs=1e-9)
    if layout == "three":
        assert ci.heading_ci95_deg == pytest.approx(0.0, abs=1e-9)
    else:
        assert ci.heading_ci95_deg is None  # the 2-point heading is assumed, not measured


@pytest.mark.parametrize("layout", ["two", "three"])
def test_the_interval_grows_with_each_source(
    vehicle: VehicleConfig, mission: MissionConfig, layout: str
) -> None:
    touches = _touches(vehicle, mission, layout)
    base = _interval(vehicle, touches, TYPICAL)
    # Each source alone gives an interval; doubling it widens the whole one.
    for name in ("joint_zero_rad", "joint_deflection_rad", "level_rad", "position_m"):
        one = Sources(**{name: getattr(TYPICAL, name)})
        alone = _interval(vehicle, touches, one).incline_ci95_deg
        assert alone > 0.01, name
        assert alone <= base.incline_ci95_deg + 1e-9, name
        wider = dataclasses.replace(TYPICAL, **{name: 2.0 * getattr(TYPICAL, name)})
        assert _interval(vehicle, touches, wider).incline_ci95_deg > base.incline_ci95_deg, name


def test_a_yaw_error_turns_the_heading_of_a_plane_from_one_hover(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """From one hover every contact turns with the yaw error: the heading by it, the incline not at all.
    The mission's 3-D layout (a body-x shift between contacts) is insensitive to it to first order:
    each turned body offset gains a component along the body x axis, which the roof already holds."""
    src = Sources(yaw_rad=math.radians(1.0))
    hover = _interval(vehicle, _touches(vehicle, mission, "three_hover"), src)
    assert hover.heading_ci95_deg == pytest.approx(1.96, rel=0.01)
    assert hover.incline_ci95_deg < 0.01
    shifted = _interval(vehicle, _touches(vehicle, mission, "three"), src)
    assert shifted.heading_ci95_deg is not None and shifted.heading_ci95_deg < 0.01


@pytest.mark.parametrize("layout", ["two", "three", "three_hover"])
def test_the_first_order_interval_matches_a_monte_carlo_of_the_same_sources(
    vehicle: VehicleConfig, mission: MissionConfig, layout: str
) -> None:
    touches = _touches(vehicle, mission, layout)
    ci = _interval(vehicle, touches, TYPICAL)
    std_inc, std_head = _monte_carlo(vehicle, touches, TYPICAL)
    assert ci.incline_ci95_deg == pytest.approx(1.96 * std_inc, rel=0.2)
    if layout != "two":
        assert ci.heading_ci95_deg is not None
        assert ci.heading_ci95_deg == pytest.approx(1.96 * std_head, rel=0.2)


def test_one_zero_error_per_joint_for_the_flight_is_not_one_per_contact(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """Three contacts by one arm in one pose from three vehicle positions: its zero error moves all three
    points alike, which leaves the plane's orientation as it is. Treated as independent errors per
    contact, the same std would give a wide interval that the Monte-Carlo does not show."""
    touches = _touches(vehicle, mission, "one_arm")
    src = Sources(joint_zero_rad=math.radians(1.0))
    correlated = _interval(vehicle, touches, src).incline_ci95_deg
    independent = _interval(vehicle, touches, src, keys=["a", "b", "c"]).incline_ci95_deg
    std_inc, _ = _monte_carlo(vehicle, touches, src, n=300)
    assert correlated < 0.01
    assert 1.96 * std_inc < 0.01
    assert independent > 0.5


def test_the_level_bias_is_one_rotation_of_every_contact(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """Both contacts from one hover: a level bias turns the pair as one, the incline by the bias across
    the slope (1.96 x 0.5 deg); independent rotations per contact would not."""
    touches = _touches(vehicle, mission, "two")
    src = Sources(level_rad=math.radians(0.5))
    correlated = _interval(vehicle, touches, src).incline_ci95_deg
    std_inc, _ = _monte_carlo(vehicle, touches, src, n=1000)
    assert correlated == pytest.approx(1.96 * 0.5, rel=0.05)
    assert correlated == pytest.approx(1.96 * std_inc, rel=0.1)


def test_residuals_of_an_overdetermined_fit_widen_the_interval(vehicle: VehicleConfig) -> None:
    """Four points, no modelled source: a planar set gives zero, one point 5 mm off gives an interval."""
    R = np.eye(3)
    J = np.eye(3)
    square = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.5, 0.2), (0.5, 0.5, 0.2)]

    def geo(points: Sequence[Vec3]) -> list[ContactGeometry]:
        return [ContactGeometry("right", p, p, J, R) for p in points]

    flat = plane_interval(geo(square), (1.0, 0.0, 0.0), R, Sources())
    assert flat.incline_ci95_deg == pytest.approx(0.0, abs=1e-9)
    off = [*square[:3], (0.5, 0.5, 0.205)]
    noisy = plane_interval(geo(off), (1.0, 0.0, 0.0), R, Sources())
    assert noisy.incline_ci95_deg > 0.2
    # The modelled independent scatter already explains it: nothing is added on top.
    explained = Sources(position_m=0.01)
    assert plane_interval(geo(off), (1.0, 0.0, 0.0), R, explained).incline_ci95_deg == pytest.approx(
        plane_interval(geo(square), (1.0, 0.0, 0.0), R, explained).incline_ci95_deg, rel=0.05
    )


def test_a_level_estimate_has_an_incline_bound_and_no_heading() -> None:
    R = np.eye(3)
    pts = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.5, 0.0)]
    geo = [ContactGeometry("right", p, p, np.eye(3), R) for p in pts]
    ci = plane_interval(geo, (1.0, 0.0, 0.0), R, Sources(position_m=0.002))
    assert ci.heading_ci95_deg is None
    assert ci.incline_ci95_deg > 0.1


def _roughness_only(points: Sequence[Vec3], s0_m: float, dof: float) -> PlaneInterval:
    R = np.eye(3)
    geo = [ContactGeometry("right", p, p, np.zeros((3, 3)), R) for p in points]
    return plane_interval(geo, (1.0, 0.0, 0.0), R, Sources(roughness_m=s0_m, roughness_dof=dof))


def test_an_estimated_roughness_takes_a_student_t_quantile_and_known_sources_the_normal() -> None:
    tan_a = math.tan(math.radians(INCLINE_DEG))
    three = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.5 * tan_a), (0.0, 0.5, 0.0)]
    ci = _roughness_only(three, 0.008, 2.0)
    assert ci.incline_ci95_deg / ci.incline_std_deg == pytest.approx(4.3027, rel=1e-3)  # t_975(2)
    R0 = np.eye(3)
    as_known = plane_interval(
        [ContactGeometry("right", p, p, np.zeros((3, 3)), R0) for p in three],
        (1.0, 0.0, 0.0),
        R0,
        Sources(roughness_m=0.008, roughness_dof=2.0, student_t=False),  # quantile: normal
    )
    assert as_known.incline_std_deg == pytest.approx(ci.incline_std_deg)
    assert as_known.incline_ci95_deg / as_known.incline_std_deg == pytest.approx(1.95996, rel=1e-4)
    R = np.eye(3)
    geo = [ContactGeometry("right", p, p, np.zeros((3, 3)), R) for p in three]
    known = plane_interval(geo, (1.0, 0.0, 0.0), R, Sources(position_m=0.008))
    assert known.incline_ci95_deg / known.incline_std_deg == pytest.approx(1.95996, rel=1e-4)


def test_roofs_whose_roughness_is_drawn_from_the_prior_are_covered_95_percent() -> None:
    """The Bayesian model the interval assumes, sampled: each roof's roughness variance from the prior
    (nu0 s0^2 / chi^2_nu0), five contacts with that scatter along the normal. The true incline lies
    inside 95 % of the intervals (with the normal's 1.96 instead of the t quantile: 86 %)."""
    rng = np.random.default_rng(11)
    tan_a = math.tan(math.radians(INCLINE_DEG))
    n = np.array([-tan_a, 0.0, -1.0]) / math.hypot(tan_a, 1.0)  # NED, up-pointing: z = x tan a below
    xy = [(0.0, 0.0), (0.5, 0.0), (0.0, 0.6), (0.5, 0.6), (0.25, 0.3)]
    s0, nu0 = 0.008, 2.0
    inside, trials = 0, 800
    for _ in range(trials):
        sigma = s0 * math.sqrt(nu0 / rng.chisquare(nu0))
        pts = []
        for x, y in xy:
            p = np.array([x, y, -x * tan_a]) + sigma * float(rng.standard_normal()) * n
            pts.append((float(p[0]), float(p[1]), float(p[2])))
        plane = estimate_plane(pts, [0.0] * 5, (1.0, 0.0, 0.0))
        ci = _roughness_only(pts, s0, nu0)
        inside += abs(plane.incline_deg - INCLINE_DEG) <= ci.incline_ci95_deg
    assert 0.93 <= inside / trials <= 0.97
