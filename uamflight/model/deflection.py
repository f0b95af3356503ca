"""Contact points corrected for the joint deflection the encoders do not see, from the joint loads.

A stage beyond the servo (a planetary or belt reduction) and a bending link yield under the load they
carry without the servo's encoder seeing it: the end-effector is off its forward kinematics by J dq, with
dq = C (J^T F + tau_g) (C the unseen joint compliance, F the roof's force on the end-effector, tau_g the
arm's own weight on its joints, mid-link masses, body frame). The
force is not measured; its line is taken along the roof's normal (a pressing end-effector, friction
neglected), and its size from the torque residual the observer gave at the contact: the body feels
tau = r x F about the CoM, with r the end-effector's position from the CoM, so
|F| = tau . (r x n) / |r x n|^2.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from uamflight.model.arm import _fk, jacobian
from uamflight.model.frames import FloatArray

if TYPE_CHECKING:
    from uamflight.config.vehicle import ArmConfig

Vec3f = tuple[float, float, float]
_MIN_LEVER = 1e-6  # |r x n| below this: the force does not show in the torque (its line passes the CoM)


def contact_force_body(tau_body_nm: Vec3f, r_body_m: FloatArray, normal_body: FloatArray) -> FloatArray:
    """The force along `normal_body` whose moment about the CoM best explains the torque (>= 0, pushing)."""
    a = np.cross(r_body_m, normal_body)
    aa = float(a @ a)
    if aa < _MIN_LEVER**2:
        return np.zeros(3)
    f = float(np.asarray(tau_body_nm, dtype=float) @ a) / aa
    return max(f, 0.0) * normal_body


_G_M_S2 = 9.80665
_DQ_RAD = 1e-6


def _link_points(q: FloatArray, lengths: tuple[float, float, float]) -> list[FloatArray]:
    """The three links' midpoints from the pivot, body frame (each link's centre of mass, taken mid-link)."""
    L1, L2, L3 = lengths
    chains = ((L1 / 2, 0.0, 0.0), (L1, L2 / 2, 0.0), (L1, L2, L3 / 2))
    return [np.array(_fk(float(q[0]), float(q[1]), float(q[2]), *c)) for c in chains]


def gravity_joint_torque(q_rad: Vec3f, arm: ArmConfig, R_wb: FloatArray) -> FloatArray:
    """The joint torques the arm's own weight loads its joints with (body frame, J_i^T m_i g)."""
    g_body = R_wb.T @ np.array([0.0, 0.0, _G_M_S2])  # NED: gravity is +z
    q = np.asarray(q_rad, dtype=float)
    tau = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = _DQ_RAD
        hi, lo = _link_points(q + e, arm.link_lengths_m), _link_points(q - e, arm.link_lengths_m)
        for m, a, b in zip(arm.link_masses_kg, hi, lo, strict=True):
            tau[k] += m * float(g_body @ (a - b)) / (2 * _DQ_RAD)
    return tau


def deflection_shift_world(
    q_rad: Vec3f,
    arm: ArmConfig,
    compliance_rad_per_nm: Vec3f,
    tau_body_nm: Vec3f,
    p_body_m: Vec3f,
    com_body_m: Vec3f,
    R_wb: FloatArray,
    normal_up_world: FloatArray,
) -> FloatArray:
    """How far the true end-effector is from its forward kinematics, world frame [m]."""
    C = np.asarray(compliance_rad_per_nm, dtype=float)
    if not np.any(C):
        return np.zeros(3)
    n_b = R_wb.T @ np.asarray(normal_up_world, dtype=float)
    r = np.asarray(p_body_m, dtype=float) - np.asarray(com_body_m, dtype=float)
    F = contact_force_body(tau_body_nm, r, n_b)
    J = jacobian(q_rad, arm)
    load = J.T @ F + gravity_joint_torque(q_rad, arm, R_wb)
    out: FloatArray = R_wb @ (J @ (C * load))
    return out
