"""The 95 % interval of a roof plane's incline and downhill heading, from the error sources of its contacts.

Each contact point is p = pos + R(roll, pitch, yaw) FK(q). The known error sources move it:
- a joint zero error z (power-up homing), one per joint and arm for the whole flight: J z rotated into
  the world, the same z on every contact of that arm;
- an unseen joint deflection d (stage backlash, compliance, link flex), per joint and contact: R J d;
- an attitude error (level bias in roll and pitch, yaw misalignment), one for the whole flight: the same
  small rotation of every body point about the vehicle origin at its own contact, and of the body x axis
  that the 2-point plane contains;
- a vehicle position error (mocap noise and latency), per contact;
- the roof's surface off its mean plane where the end-effector rests (sheet profile, shingle steps), per
  contact along the normal: a prior std, updated by the residuals when there are more points than the
  fit needs (pooled: the prior counts as `roughness_dof` residual degrees of freedom).
They are stacked with their correlations into the covariance of x = [p_1 .. p_N, axis] (G diag(std^2)
G^T), and propagated to first order (central differences through the very fit that made the estimate)
to the roof gradient g = (n_x, n_y) / -n_z, whose length is tan(incline) and whose direction is the
downhill heading. With more points than the fit needs, the residuals' scatter beyond what the other
independent sources explain is the roughness evidence pooled with its prior.

The half-widths are a 95 % quantile times the std of the linearized estimate: the true value is
expected within estimate +- half-width. The roughness variance is itself estimated (on its prior's
`roughness_dof` plus the residuals' N - 3 degrees of freedom), so the quantile is a Student t's with
the Welch-Satterthwaite degrees of freedom of known-plus-roughness variance (1.96 when the known sources
dominate, 4.3 for a 3-point plane on a rough roof): an interval on few residuals is as wide as they
allow. A level estimate (|g| is not differentiable at 0) takes the F(2, dof) quantile of |g| along its
widest direction (Rayleigh's sqrt(-2 ln 0.05) as dof grows). A 2-point plane assumes the roof's heading
from the body x axis: its heading half-width is None, because the one thing that sets its error (how far
the roof is from heading-aligned) no sensor sees; its incline interval holds under that assumption.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uamflight.model.arm import jacobian
from uamflight.model.frames import FloatArray, euler_to_matrix, matrix_to_euler, quat_to_matrix
from uamflight.model.student_t import rayleigh_quantile_95, t_quantile_975, welch_satterthwaite_dof
from uamflight.model.surface import fit_plane, plane_from_two_points_and_axis

if TYPE_CHECKING:
    from uamflight.config.mission import PlaneUncertaintyConfig
    from uamflight.config.vehicle import ArmConfig

Vec3f = tuple[float, float, float]
_STEP_M = 1e-6  # central-difference step on point and axis coordinates
_STEP_RAD = 1e-6  # central-difference step on the attitude angles
_LEVEL_GRADIENT = 1e-9  # |g| below this: a level estimate, heading undefined


@dataclass(frozen=True)
class Sources:
    """One standard deviation of each error source, SI units (see `PlaneUncertaintyConfig`)."""

    joint_zero_rad: float = 0.0
    joint_deflection_rad: float = 0.0
    level_rad: float = 0.0
    yaw_rad: float = 0.0
    position_m: float = 0.0
    roughness_m: float = 0.0
    roughness_dof: float = 2.0
    student_t: bool = True  # False: the normal's quantile, as if the roughness variance were known

    @classmethod
    def from_config(cls, cfg: PlaneUncertaintyConfig) -> Sources:
        return cls(
            joint_zero_rad=math.radians(cfg.joint_zero_std_deg),
            joint_deflection_rad=math.radians(cfg.joint_deflection_std_deg),
            level_rad=math.radians(cfg.level_std_deg),
            yaw_rad=math.radians(cfg.yaw_std_deg),
            position_m=cfg.position_std_m,
            roughness_m=cfg.roughness_std_m,
            roughness_dof=cfg.roughness_prior_dof,
            student_t=cfg.quantile == "student_t",
        )


@dataclass(frozen=True)
class ContactGeometry:
    """What moves one contact point: the arm (the key its joint zero errors are shared by), the body
    point and the arm Jacobian at the contact's joint angles, and the attitude that placed it."""

    arm: str
    point_world_m: Vec3f
    p_body_m: Vec3f
    jacobian_body: FloatArray  # d p_body / d q (3x3) [m/rad]
    R_wb: FloatArray  # body-to-world attitude at the contact


def contact_geometry(
    arm_key: str,
    point_world_m: Vec3f,
    p_body_m: Vec3f,
    q_rad: Vec3f,
    q_wxyz: tuple[float, float, float, float],
    arm: ArmConfig,
) -> ContactGeometry:
    return ContactGeometry(arm_key, point_world_m, p_body_m, jacobian(q_rad, arm), quat_to_matrix(q_wxyz))


@dataclass(frozen=True)
class PlaneInterval:
    incline_ci95_deg: float
    heading_ci95_deg: float | None  # None: the heading is assumed (2 points) or undefined (level)
    incline_std_deg: float
    heading_std_deg: float | None


def _attitude_columns(R_wb: FloatArray, v_body: FloatArray) -> FloatArray:
    """d (R v) / d (roll, pitch, yaw) (3x3): how an attitude error moves the world image of v."""
    roll, pitch, yaw = matrix_to_euler(R_wb)
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = _STEP_RAD
        hi = euler_to_matrix(roll + e[0], pitch + e[1], yaw + e[2]) @ v_body
        lo = euler_to_matrix(roll - e[0], pitch - e[1], yaw - e[2]) @ v_body
        cols.append((hi - lo) / (2.0 * _STEP_RAD))
    out: FloatArray = np.stack(cols, axis=1)
    return out


def stacked_covariance(
    contacts: Sequence[ContactGeometry], axis_world: Vec3f, R_axis: FloatArray, src: Sources
) -> tuple[FloatArray, FloatArray]:
    """(cov, independent part) of x = [p_1 .. p_N, axis], (3N+3)^2, with the flight-wide terms correlated.

    `R_axis` is the attitude the body x axis `axis_world` was taken from (planning time).
    """
    n = len(contacts)
    dim = 3 * n + 3
    arms = sorted({c.arm for c in contacts})
    # Error vector: joint zeros (3 per arm), attitude (roll, pitch, yaw), then per contact deflection (3)
    # and position (3). G maps it to x; S holds its standard deviations.
    n_err = 3 * len(arms) + 3 + 6 * n
    G = np.zeros((dim, n_err))
    S = np.zeros(n_err)
    att = 3 * len(arms)
    S[:att] = src.joint_zero_rad
    S[att : att + 2] = src.level_rad
    S[att + 2] = src.yaw_rad
    for i, c in enumerate(contacts):
        rows = slice(3 * i, 3 * i + 3)
        RJ = c.R_wb @ c.jacobian_body
        a = 3 * arms.index(c.arm)
        G[rows, a : a + 3] = RJ
        G[rows, att : att + 3] = _attitude_columns(c.R_wb, np.asarray(c.p_body_m, dtype=float))
        d = att + 3 + 6 * i
        G[rows, d : d + 3] = RJ
        S[d : d + 3] = src.joint_deflection_rad
        G[rows, d + 3 : d + 6] = np.eye(3)
        S[d + 3 : d + 6] = src.position_m
    # The axis is R_axis e_x: only the attitude error moves it.
    axis_b = R_axis.T @ np.asarray(axis_world, dtype=float)
    G[3 * n :, att : att + 3] = _attitude_columns(R_axis, axis_b)
    GS = G * S
    cov: FloatArray = GS @ GS.T
    ind = GS[:, att + 3 :]
    cov_ind: FloatArray = ind @ ind.T
    return cov, cov_ind


def _gradient(x: FloatArray, n_points: int) -> FloatArray:
    """The roof gradient (n_x, n_y) / -n_z of the plane the mission fits (registration.estimate_plane)."""
    P = x[: 3 * n_points].reshape(n_points, 3)
    if n_points >= 3:
        plane = fit_plane(P)
    else:
        ax = (float(x[-3]), float(x[-2]), 0.0)  # the mission's axis is taken horizontal
        plane = plane_from_two_points_and_axis(P[0], P[1], ax)
    nx, ny, nz = plane.normal
    return np.array([nx / -nz, ny / -nz])


def _gradient_jacobian(x: FloatArray, n_points: int) -> FloatArray:
    H = np.zeros((2, x.size))
    for k in range(x.size):
        e = np.zeros(x.size)
        e[k] = _STEP_M
        H[:, k] = (_gradient(x + e, n_points) - _gradient(x - e, n_points)) / (2.0 * _STEP_M)
    return H


def plane_interval(
    contacts: Sequence[ContactGeometry],
    axis_world: Vec3f,
    R_axis: FloatArray,
    src: Sources,
) -> PlaneInterval:
    """The 95 % half-widths of the plane `registration.estimate_plane` fits to these contacts.

    `axis_world` is the body x axis it was given (used by a 2-point plane), `R_axis` the attitude it
    came from. Raises DegenerateGeometryError when the points do not define a plane.
    """
    n = len(contacts)
    pts = np.array([c.point_world_m for c in contacts], dtype=float).reshape(n, 3)
    x = np.concatenate([pts.ravel(), np.asarray(axis_world, dtype=float)])
    cov, cov_ind = stacked_covariance(contacts, axis_world, R_axis, src)
    g = _gradient(x, n)
    normal = np.array([g[0], g[1], -1.0]) / math.sqrt(1.0 + g[0] ** 2 + g[1] ** 2)
    rough_var = src.roughness_m**2 if n <= 3 else _pooled_roughness(pts, normal, cov_ind, src)
    # The roughness variance is estimated (its prior's dof plus the residuals'): its share of the
    # interval is a Student t's, the known sources' a normal's (Welch-Satterthwaite combines them).
    rough_dof = src.roughness_dof + max(0, n - 3) if src.student_t else math.inf
    H = _gradient_jacobian(x, n)
    cov_g = H @ cov @ H.T
    cov_g_rough = H @ _per_point_normal(n, normal, rough_var, x.size) @ H.T
    r = float(np.hypot(g[0], g[1]))
    if r < _LEVEL_GRADIENT:
        # Level: the incline's spread is that of |g|; bound it by the widest direction.
        lam, vecs = np.linalg.eigh(cov_g + cov_g_rough)
        w = vecs[:, -1]
        var, var_r = float(lam[-1]), float(w @ cov_g_rough @ w)
        dof = welch_satterthwaite_dof(var - var_r, var_r, rough_dof)
        std = math.degrees(math.sqrt(max(var, 0.0)))
        return PlaneInterval(rayleigh_quantile_95(dof) * std, None, std, None)
    d_incline = g / (r * (1.0 + r * r))
    var_i, var_ir = _variances(d_incline, cov_g, cov_g_rough)
    std_i = math.degrees(math.sqrt(var_i + var_ir))
    ci_i = t_quantile_975(welch_satterthwaite_dof(var_i, var_ir, rough_dof)) * std_i
    if n < 3:
        return PlaneInterval(ci_i, None, std_i, None)
    d_heading = np.array([-g[1], g[0]]) / (r * r)
    var_h, var_hr = _variances(d_heading, cov_g, cov_g_rough)
    std_h = math.degrees(math.sqrt(var_h + var_hr))
    ci_h = t_quantile_975(welch_satterthwaite_dof(var_h, var_hr, rough_dof)) * std_h
    return PlaneInterval(ci_i, min(ci_h, 180.0), std_i, std_h)


def _variances(d: FloatArray, cov_known: FloatArray, cov_rough: FloatArray) -> tuple[float, float]:
    """(known, roughness) variance of the scalar d . g."""
    return max(float(d @ cov_known @ d), 0.0), max(float(d @ cov_rough @ d), 0.0)


def _per_point_normal(n_points: int, normal: FloatArray, var_m2: float, dim: int) -> FloatArray:
    """Independent variance `var_m2` of every point along the plane normal, in the (dim x dim) layout."""
    out = np.zeros((dim, dim))
    block = var_m2 * np.outer(normal, normal)
    for i in range(n_points):
        out[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = block
    return out


def _pooled_roughness(P: FloatArray, normal: FloatArray, cov_ind: FloatArray, src: Sources) -> float:
    """The roughness variance: its prior pooled with the residuals' scatter beyond the other sources.

    With N > 3 points the fit has N - 3 degrees of freedom left: s^2 = sum(d^2) / (N - 3) estimates the
    independent scatter along the normal. What the modelled independent sources (deflection, position)
    explain of it is not counted twice; the rest is roughness evidence, weighted against the prior's
    `roughness_dof` (a scaled-inverse-chi^2 update): a flat roof probed often narrows its interval, a
    rough one widens it.
    """
    n_pts = P.shape[0]
    plane = fit_plane(P)
    s2 = n_pts * plane.residual_rms_m**2 / (n_pts - 3)
    modelled = float(
        np.mean([normal @ cov_ind[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] @ normal for i in range(n_pts)])
    )
    excess = max(0.0, s2 - modelled)
    dof = float(n_pts - 3)
    return float((src.roughness_dof * src.roughness_m**2 + dof * excess) / (src.roughness_dof + dof))


def normal_sigmas_m(contacts: Sequence[ContactGeometry], normal: Vec3f, src: Sources) -> list[float]:
    """Each point's std along `normal` from its own (independent) sources and the roughness prior.

    What a contact's distance to the plane of the others is compared with (model.robust_plane): the
    flight-wide sources (joint zeros, attitude) move every point alike and stay out of it.
    """
    nrm = np.asarray(normal, dtype=float)
    axis = (1.0, 0.0, 0.0)
    _, cov_ind = stacked_covariance(contacts, axis, np.eye(3), src)
    out = []
    for i in range(len(contacts)):
        var = float(nrm @ cov_ind[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] @ nrm) + src.roughness_m**2
        out.append(math.sqrt(max(var, 0.0)))
    return out
