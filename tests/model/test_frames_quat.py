"""The scalar quaternion helpers against the matrix convention they must agree with."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from uamflight.model.frames import euler_to_matrix, euler_to_quat, quat_mul, quat_to_matrix

ANGLE = st.floats(-3.1, 3.1)


@given(ANGLE, st.floats(-1.5, 1.5), ANGLE)
def test_euler_to_quat_is_euler_to_matrix(roll: float, pitch: float, yaw: float) -> None:
    np.testing.assert_allclose(
        quat_to_matrix(euler_to_quat(roll, pitch, yaw)), euler_to_matrix(roll, pitch, yaw), atol=1e-12
    )


@given(ANGLE, ANGLE, ANGLE, ANGLE, ANGLE, ANGLE)
def test_quat_mul_composes_rotations(
    r1: float, p1: float, y1: float, r2: float, p2: float, y2: float
) -> None:
    a, b = euler_to_quat(r1, p1 / 2, y1), euler_to_quat(r2, p2 / 2, y2)
    np.testing.assert_allclose(
        quat_to_matrix(quat_mul(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12
    )
