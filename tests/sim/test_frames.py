"""The one frame conversion (uamflight_sim.physics.frames) and the sign of a body torque in the app frame."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from sim_helpers import no_roof

from uamflight.model.frames import euler_to_matrix, matrix_to_quat, quat_to_matrix
from uamflight_sim.physics import frames as pf
from uamflight_sim.physics.world import World


def test_level_north_is_180_deg_about_x() -> None:
    assert pf.quat_pb_to_ned(pf.LEVEL_PB) == (1.0, 0.0, 0.0, 0.0)
    q = pf.quat_ned_to_pb((1.0, 0.0, 0.0, 0.0))
    assert abs(sum(a * b for a, b in zip(q, pf.LEVEL_PB, strict=True))) == pytest.approx(
        1.0
    )  # same up to sign


@pytest.mark.parametrize("rpy", [(0.3, -0.2, 1.0), (-1.0, 0.5, -2.5), (0.0, 0.0, 3.0)])
def test_quaternion_conversion_matches_rotation_matrices(rpy: tuple[float, float, float]) -> None:
    R_ned = euler_to_matrix(*rpy)
    q_ned = matrix_to_quat(R_ned)
    q_pb = pf.quat_ned_to_pb(q_ned)
    R_pb = np.array(p.getMatrixFromQuaternion(q_pb)).reshape(3, 3)
    C = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(C @ R_pb, R_ned, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(pf.quat_pb_to_ned(q_pb)), R_ned, atol=1e-12)
    v = (0.1, -0.7, 0.4)
    np.testing.assert_allclose(pf.rotate_pb(q_pb, v), R_pb @ v, atol=1e-12)
    np.testing.assert_allclose(pf.rotate_pb_inv(q_pb, v), R_pb.T @ v, atol=1e-12)


@pytest.mark.sitl
def test_positive_roll_torque_gives_positive_roll_rate_and_right_side_down(vehicle) -> None:  # type: ignore[no-untyped-def]
    w = World(vehicle, no_roof())
    try:
        p.setGravity(0, 0, 0, physicsClientId=w.cid)
        w.place((0.0, 0.0, -2.0), (math.cos(0.4), 0.0, 0.0, math.sin(0.4)), {})  # yawed 46 deg
        for _ in range(50):
            w.apply_wrench(0.0, 0.0, 0.0, 1.0, 0.0, 0.0)  # +Mx body FRD: roll right
            w.step()
        _, q = w.base_pose_pb()
        _, ang = w.base_velocity_pb()
        wx, wy, wz = pf.body_rates(q, ang)
        assert wx > 0.1 and abs(wy) < 0.05 * wx and abs(wz) < 0.05 * wx
        # The body's +y (right) axis now points down (+z NED): roll right.
        R = quat_to_matrix(pf.quat_pb_to_ned(q))
        assert R[2, 1] > 0.0
    finally:
        w.close()
