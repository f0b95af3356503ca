"""model.swing: the climb that keeps an arm's swing clear of every roof through a contact point."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from uamflight.config import load_mission, load_vehicle
from uamflight.model import arm as kin
from uamflight.model.swing import chain_points, climb_to_clear_m, swing_poses

VEHICLE = load_vehicle()
MISSION = load_mission()
ARM = VEHICLE.arms["right"]
Q_UP = MISSION.after_contact.raised_q_rad["right"]
D = (0.0, 0.2 / math.hypot(0.2, 1.0), 1.0 / math.hypot(0.2, 1.0))  # the right arm's probing direction
START = MISSION.probing.start_body_m["right"]


def _along(s: float) -> tuple[float, float, float]:
    return (START[0] + s * D[0], START[1] + s * D[1], START[2] + s * D[2])


def _q(p: tuple[float, float, float]) -> tuple[float, float, float]:
    q = kin.inverse_kinematics(p, ARM)
    return (float(q[0]), float(q[1]), float(q[2]))


def test_swing_poses_run_every_joint_at_the_same_speed_to_its_goal() -> None:
    a, b = (1.5, -0.2, 1.7), (0.35, 0.0, 0.5)
    poses = list(swing_poses(a, b))
    assert poses[0] == a and poses[-1] == pytest.approx(b)
    longest = max(abs(y - x) for x, y in zip(a, b, strict=True))
    for k, q in enumerate(poses):
        s = longest * k / (len(poses) - 1)
        for j in range(3):
            moved = abs(q[j] - a[j])
            assert moved == pytest.approx(min(abs(b[j] - a[j]), s))
    assert all(
        max(abs(y - x) for x, y in zip(p, n, strict=True)) <= 0.02 + 1e-12
        for p, n in itertools.pairwise(poses)
    )


def test_the_chain_ends_at_the_end_effector() -> None:
    q = (1.2, 0.1, 0.9)
    pts = chain_points(q, ARM)
    assert pts[0] == ARM.pivot_body_m
    assert pts[-1] == pytest.approx(tuple(kin.forward_kinematics(q, ARM)))


def test_a_swing_high_above_the_contact_needs_no_climb_and_one_below_it_needs_the_difference() -> None:
    q = (0.35, 0.0, 0.5)  # the raised pose: end-effector ~0.6 m above the body
    below = (0.0, 0.4, 2.0)  # a contact 2 m under the body
    assert climb_to_clear_m(q, q, ARM, below, 45.0, 0.05) == 0.0
    # 1 m higher contact: exactly 1 m more climb, as long as any is needed
    high = (0.0, 0.4, -1.0)
    higher = (0.0, 0.4, -2.0)
    c1 = climb_to_clear_m(q, q, ARM, high, 30.0, 0.05)
    c2 = climb_to_clear_m(q, q, ARM, higher, 30.0, 0.05)
    assert c1 > 0.0 and c2 == pytest.approx(c1 + 1.0)


@pytest.mark.parametrize("s_contact", [0.15, 0.25, 0.35])
def test_after_the_climb_every_roof_up_to_the_bound_stays_below_the_arm(s_contact: float) -> None:
    """Planes through the contact point at every heading and incline <= the bound: the arm's chain, at
    each checked pose and along each straight link, is at least the margin above each of them."""
    contact = _along(s_contact)
    q_from = _q(_along(s_contact - 0.08))
    bound, margin = 45.0, 0.07
    climb = climb_to_clear_m(q_from, Q_UP, ARM, contact, bound, margin)
    rng = random.Random(7)
    worst = math.inf
    for _ in range(200):
        heading = rng.uniform(0.0, 2.0 * math.pi)
        slope = math.tan(math.radians(rng.uniform(0.0, bound)))
        gx, gy = slope * math.cos(heading), slope * math.sin(heading)  # height rises along (gx, gy)
        for q in swing_poses(q_from, Q_UP):
            pts = chain_points(q, ARM)
            for a, b in itertools.pairwise(pts):
                for t in (0.0, 0.25, 0.5, 0.75, 1.0):
                    x, y, z = (a[i] + t * (b[i] - a[i]) for i in range(3))
                    roof_up = gx * (x - contact[0]) + gy * (y - contact[1])
                    worst = min(worst, (contact[2] - z + climb) - roof_up)
    assert worst >= margin - 1e-9


def test_the_climb_is_tight_a_roof_at_the_bound_touches_the_margin() -> None:
    """One centimetre less and some roof at the bound comes within the margin: the cone is not looser
    than the planes it stands for (its steepest line through the worst point is such a plane)."""
    contact = _along(0.1)
    q_from = _q(_along(0.02))
    climb = climb_to_clear_m(q_from, Q_UP, ARM, contact, 45.0, 0.07)
    assert climb > 0.01
    # the worst point and the plane that rises toward it at 45 deg
    worst, where = -math.inf, (0.0, 0.0, 0.0)
    for q in swing_poses(q_from, Q_UP):
        for p in chain_points(q, ARM):
            need = math.hypot(p[0] - contact[0], p[1] - contact[1]) + 0.07 - (contact[2] - p[2])
            if need > worst:
                worst, where = need, p
    assert worst == pytest.approx(climb)
    r = math.hypot(where[0] - contact[0], where[1] - contact[1])
    clearance = (contact[2] - where[2] + climb - 0.01) - r * math.tan(math.radians(45.0))
    assert clearance < 0.07


def test_a_steeper_bound_or_a_wider_margin_never_needs_less() -> None:
    contact = _along(0.2)
    q_from = _q(_along(0.12))
    c = [climb_to_clear_m(q_from, Q_UP, ARM, contact, inc, 0.07) for inc in (20.0, 35.0, 45.0, 60.0)]
    assert c == sorted(c)
    m = [climb_to_clear_m(q_from, Q_UP, ARM, contact, 45.0, mm) for mm in (0.0, 0.05, 0.1)]
    assert m == sorted(m)


def test_the_swing_to_the_landing_pose_at_the_approach_point_clears_any_plannable_roof() -> None:
    """landing.set_arms_in_flight swings the arms on the align's last leg, at the approach point (or above
    it): from any pose the probing leaves them in, every chain point stays well clear of the roof, for
    every incline the planner accepts and every heading."""
    import numpy as np

    from uamflight.errors import LandingRefused
    from uamflight.model.frames import euler_to_matrix
    from uamflight.model.landing import plan_landing
    from uamflight.model.surface import Plane

    worst = math.inf
    planned = 0
    for inc_deg, heading_deg in itertools.product(range(0, 39, 4), range(0, 360, 45)):
        a, h = math.radians(inc_deg), math.radians(heading_deg)
        n_up = (math.sin(a) * math.cos(h), math.sin(a) * math.sin(h), -math.cos(a))  # NED
        up, centroid = np.array(n_up), np.array([2.0, 0.0, -0.8])
        plane = Plane(n_up, (2.0, 0.0, -0.8), float(inc_deg), float(heading_deg), 0.0, 4, 2.0, 10.0)
        try:
            lp = plan_landing(plane, VEHICLE, MISSION.landing, MISSION.surface, 4)
        except LandingRefused:
            continue
        planned += 1
        R = euler_to_matrix(0.0, 0.0, lp.yaw_rad)
        at = np.array(lp.approach_ned_m)
        for side in ("right", "left"):
            arm = VEHICLE.arms[side]
            q_start = kin.inverse_kinematics(MISSION.probing.start_body_m[side], arm)
            froms = (tuple(float(v) for v in q_start), MISSION.after_contact.raised_q_rad[side],
                     MISSION.probing.pose_q_rad[side])  # fmt: skip
            for q0 in froms:
                for q in swing_poses(q0, tuple(lp.q_rad[side])):  # type: ignore[arg-type]
                    for p in chain_points(q, arm):
                        worst = min(worst, float(up @ (at + R @ np.asarray(p) - centroid)))
    assert planned >= 80
    assert worst > 0.4, worst
