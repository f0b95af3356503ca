"""Arm kinematics against the authors' formula, IK round trips, Jacobian vs finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uamflight.config import ARM_SIDES, load_vehicle
from uamflight.errors import UnreachableError
from uamflight.model import arm

VEHICLE = load_vehicle()
ARMS = [VEHICLE.arms["right"], VEHICLE.arms["left"]]

angles = st.tuples(*(st.floats(lim.min_rad, lim.max_rad) for lim in ARMS[0].limits))


def authors_fk(q: tuple[float, float, float], L1: float, L2: float, L3: float) -> np.ndarray:
    """The authors' forward kinematics exactly as written in notes/seed-system.md."""
    q1, q2, q3 = q
    x = -(L2 + L3 * math.cos(q3)) * math.sin(q2)
    y = (
        L1 * math.sin(q1)
        + L2 * math.sin(q1) * math.cos(q2)
        + L3 * math.sin(q1) * math.cos(q2) * math.cos(q3)
        + L3 * math.sin(q3) * math.cos(q1)
    )
    z = (
        -L1 * math.cos(q1)
        - L2 * math.cos(q1) * math.cos(q2)
        + L3 * math.sin(q1) * math.sin(q3)
        - L3 * math.cos(q1) * math.cos(q2) * math.cos(q3)
    )
    return np.array([x, y, z])


@given(q=st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10)))
def test_fk_equals_authors_formula_for_any_q(q: tuple[float, float, float]) -> None:
    a = ARMS[0]
    np.testing.assert_allclose(
        arm.forward_kinematics(q, a), authors_fk(q, *a.link_lengths_m), rtol=0, atol=1e-12
    )


def test_fk_zero_pose_points_up() -> None:
    a = ARMS[0]
    p = arm.forward_kinematics((0.0, 0.0, 0.0), a)
    np.testing.assert_allclose(p, [0.0, 0.0, -a.reach_m], atol=1e-15)


def test_batch_fk_matches_scalar() -> None:
    a = ARMS[1]
    Q = arm.sample_joints(a, 200, seed=3)
    P = arm.forward_kinematics_batch(Q, a)
    for q, p in zip(Q, P, strict=True):
        np.testing.assert_allclose(p, arm.forward_kinematics(q, a), atol=1e-15)


@settings(max_examples=300, deadline=None)
@given(q=angles, side=st.sampled_from([0, 1]))
def test_ik_round_trip(q: tuple[float, float, float], side: int) -> None:
    a = ARMS[side]
    p = arm.forward_kinematics(q, a)
    q_ik = arm.inverse_kinematics(p, a, q_near=q)
    assert arm.within_limits(q_ik, a)
    np.testing.assert_allclose(arm.forward_kinematics(q_ik, a), p, rtol=0, atol=1e-9)


def test_ik_picks_solution_nearest_q_near() -> None:
    a = ARMS[0]
    q = np.array([0.9, 0.1, 1.2])
    p = arm.forward_kinematics(q, a)
    np.testing.assert_allclose(arm.inverse_kinematics(p, a, q_near=q + 0.05), q, atol=1e-9)
    # The elbow-flipped solution exists for this point; asking near it returns it.
    other = arm.inverse_kinematics(p, a, q_near=(q[0] + 1.0, q[1], -q[2]))
    assert abs(other[2] - q[2]) > 0.5
    np.testing.assert_allclose(arm.forward_kinematics(other, a), p, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(q=angles)
def test_jacobian_matches_central_differences(q: tuple[float, float, float]) -> None:
    a = ARMS[0]
    J = arm.jacobian(q, a)
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        num = (arm.forward_kinematics(np.array(q) + dq, a) - arm.forward_kinematics(np.array(q) - dq, a)) / (
            2 * h
        )
        np.testing.assert_allclose(J[:, j], num, atol=1e-6)


@pytest.mark.parametrize(
    "p",
    [
        (0.0, 0.0, -0.9),  # beyond the reach (0.721 m)
        (0.0, 0.8, 0.0),
        (0.0, 0.0, 0.0),  # at the pivot: inside the inner hole
        (0.5, 0.0, -0.3),  # too far out of plane for q2 in +-0.6
        (0.18, 0.45, 0.11),  # the seed landing setpoint on flat ground needs q2 < -0.6
        (float("nan"), 0.0, 0.0),
    ],
)
def test_unreachable_raises(p: tuple[float, float, float]) -> None:
    with pytest.raises(UnreachableError):
        arm.inverse_kinematics(p, ARMS[0])


@settings(max_examples=200, deadline=None)
@given(
    p=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
)
def test_ik_never_returns_a_wrong_answer(p: tuple[float, float, float]) -> None:
    a = ARMS[0]
    try:
        q = arm.inverse_kinematics(p, a)
    except UnreachableError:
        return
    assert arm.within_limits(q, a)
    np.testing.assert_allclose(arm.forward_kinematics(q, a), p, atol=1e-9)


def test_workspace_shape_and_reach() -> None:
    a = ARMS[0]
    W = arm.workspace(a, 5000)
    assert W.shape == (5000, 3)
    assert np.max(np.linalg.norm(W, axis=1)) <= a.reach_m + 1e-12
    # 360 degrees around the pivot axis: points in every 30-degree sector of the YZ plane.
    ang = np.degrees(np.arctan2(W[:, 1], -W[:, 2]))
    counts, _ = np.histogram(ang, bins=12, range=(-180, 180))
    assert np.all(counts > 0)


def test_pivot_separation_rule_with_wrap() -> None:
    assert arm.pivots_separated(1.0, -1.0, 1.3)
    assert not arm.pivots_separated(0.5, -0.5, 1.3)
    assert not arm.pivots_separated(3.0, -3.0, 1.3)  # 0.28 rad apart across +-pi
    assert arm.pivots_separated(math.pi / 3, -math.pi / 3, 1.3)


def test_stowed_pose_is_flat_landing_pose() -> None:
    for side, y in zip(ARM_SIDES, (0.45, -0.45), strict=True):
        p = arm.forward_kinematics(VEHICLE.arms[side].stowed_q_rad, VEHICLE.arms[side])
        np.testing.assert_allclose(p, [0.15, y, VEHICLE.landing_gear.leg_height_m], atol=1e-4)
