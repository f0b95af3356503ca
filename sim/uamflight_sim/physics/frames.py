"""The one place where the app's frames meet PyBullet's.

PyBullet's world is z-up with gravity along -z. We use the PyBullet world W = (north, west, up), i.e.
NED rotated 180 deg about north: v_W = C v_NED with C = diag(1, -1, -1) (a proper rotation, det +1, and
its own inverse). Every link of the vehicle is built in body FRD coordinates, so the base orientation q_W
maps FRD vectors into W and the NED attitude is R_NED = C R_W. A level vehicle facing north therefore has
the PyBullet orientation "180 deg about x", quaternion (x, y, z, w) = (1, 0, 0, 0).

Quaternions: the app uses (w, x, y, z), PyBullet (x, y, z, w). q_NED = q_C * q_W with q_C = (0, 1, 0, 0)
(wxyz), which in components is (w, x, y, z)_NED = (-x_W, w_W, -z_W, y_W).
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
QuatXYZW = tuple[float, float, float, float]
QuatWXYZ = tuple[float, float, float, float]

#: Level, facing north, in PyBullet (x, y, z, w).
LEVEL_PB: QuatXYZW = (1.0, 0.0, 0.0, 0.0)


def ned_to_pb(v: Vec3) -> Vec3:
    return (v[0], -v[1], -v[2])


pb_to_ned = ned_to_pb  # C is its own inverse


def quat_pb_to_ned(q: QuatXYZW) -> QuatWXYZ:
    """PyBullet base orientation (xyzw, FRD -> W) to the app's attitude (wxyz, FRD -> NED)."""
    x, y, z, w = q
    qw, qx, qy, qz = -x, w, -z, y
    if qw < 0.0:  # canonical: w >= 0, as frames.matrix_to_quat
        return (-qw, -qx, -qy, -qz)
    return (qw, qx, qy, qz)


def quat_ned_to_pb(q: QuatWXYZ) -> QuatXYZW:
    """Inverse of `quat_pb_to_ned`: q_W = q_C^-1 * q_NED, q_C^-1 = (0, -1, 0, 0)."""
    w, x, y, z = q
    # (0,-1,0,0) * (w,x,y,z) = (x, -w, z, -y) in wxyz
    return (-w, z, -y, x)


def yaw_quat_ned(yaw_rad: float) -> QuatWXYZ:
    return (math.cos(yaw_rad / 2.0), 0.0, 0.0, math.sin(yaw_rad / 2.0))


def body_rates(q: QuatXYZW, w_world: Vec3) -> Vec3:
    """Body FRD angular velocity from PyBullet's world-frame one: w_b = R_W^T w_W (scalar math, fast)."""
    x, y, z, w = q
    wx, wy, wz = w_world
    # Rows of R_W (body -> W); R^T w is the dot product of each column with w.
    r00 = 1 - 2 * (y * y + z * z)
    r01 = 2 * (x * y - w * z)
    r02 = 2 * (x * z + w * y)
    r10 = 2 * (x * y + w * z)
    r11 = 1 - 2 * (x * x + z * z)
    r12 = 2 * (y * z - w * x)
    r20 = 2 * (x * z - w * y)
    r21 = 2 * (y * z + w * x)
    r22 = 1 - 2 * (x * x + y * y)
    return (
        r00 * wx + r10 * wy + r20 * wz,
        r01 * wx + r11 * wy + r21 * wz,
        r02 * wx + r12 * wy + r22 * wz,
    )


def rotate_pb(q: QuatXYZW, v: Vec3) -> Vec3:
    """R_W v: a body FRD vector in the PyBullet world."""
    x, y, z, w = q
    vx, vy, vz = v
    return (
        (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
        2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
        2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz,
    )


def rotate_pb_inv(q: QuatXYZW, v: Vec3) -> Vec3:
    """R_W^T v: a PyBullet-world vector in body FRD."""
    return body_rates(q, v)
