"""3R arm kinematics in the authors' convention (notes/seed-system.md).

q1 pivots about body x, q2 tilts the rest of the arm out of the pivot plane (toward -x for q2 > 0),
q3 is the elbow. q = 0 points the arm straight up (-z, FRD). With B = L2 + L3 cos q3,
rho = L1 + B cos q2 and h = L3 sin q3 the end-effector relative to the pivot is

    x = -B sin q2,   y = rho sin q1 + h cos q1,   z = -rho cos q1 + h sin q1,

which is the authors' formula regrouped. The inverse is analytic: |p|^2 gives a quadratic in cos q3,
x and the sign of the remaining term give q2, and a 2-D rotation gives q1.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from uamflight.errors import UnreachableError
from uamflight.model.frames import FloatArray

if TYPE_CHECKING:
    from uamflight.config.vehicle import ArmConfig

_LIMIT_TOL_RAD = 1e-9
_FK_TOL_M = 1e-9


def _fk(q1: float, q2: float, q3: float, L1: float, L2: float, L3: float) -> tuple[float, float, float]:
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    return -B * s2, rho * s1 + h * c1, -rho * c1 + h * s1


def forward_kinematics(q: FloatArray | tuple[float, float, float], arm: ArmConfig) -> FloatArray:
    """End-effector position in the body frame [m] for joint angles q [rad]."""
    L1, L2, L3 = arm.link_lengths_m
    x, y, z = _fk(float(q[0]), float(q[1]), float(q[2]), L1, L2, L3)
    px, py, pz = arm.pivot_body_m
    return np.array([x + px, y + py, z + pz])


def forward_kinematics_batch(Q: FloatArray, arm: ArmConfig) -> FloatArray:
    """Vectorized forward kinematics: Q of shape (n, 3) -> positions (n, 3) [m]."""
    L1, L2, L3 = arm.link_lengths_m
    Q = np.asarray(Q, dtype=float)
    s1, c1 = np.sin(Q[:, 0]), np.cos(Q[:, 0])
    s2, c2 = np.sin(Q[:, 1]), np.cos(Q[:, 1])
    s3, c3 = np.sin(Q[:, 2]), np.cos(Q[:, 2])
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    out: FloatArray = np.stack([-B * s2, rho * s1 + h * c1, -rho * c1 + h * s1], axis=1)
    out += np.asarray(arm.pivot_body_m, dtype=float)
    return out


def jacobian(q: FloatArray | tuple[float, float, float], arm: ArmConfig) -> FloatArray:
    """d p / d q (3x3), end-effector linear velocity in the body frame per joint rate."""
    L1, L2, L3 = arm.link_lengths_m
    q1, q2, q3 = float(q[0]), float(q[1]), float(q[2])
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    return np.array(
        [
            [0.0, -B * c2, L3 * s3 * s2],
            [c1 * rho - s1 * h, -s1 * s2 * B, -s1 * c2 * L3 * s3 + c1 * L3 * c3],
            [s1 * rho + c1 * h, c1 * s2 * B, c1 * c2 * L3 * s3 + s1 * L3 * c3],
        ]
    )


def within_limits(
    q: FloatArray | tuple[float, float, float], arm: ArmConfig, tol: float = _LIMIT_TOL_RAD
) -> bool:
    return all(
        lim.min_rad - tol <= float(v) <= lim.max_rad + tol for v, lim in zip(q, arm.limits, strict=True)
    )


def clamp_to_limits(q: tuple[float, float, float], arm: ArmConfig) -> tuple[float, float, float]:
    """q with each joint clipped into its limits."""
    a, b, c = (max(lim.min_rad, min(lim.max_rad, v)) for v, lim in zip(q, arm.limits, strict=True))
    return (a, b, c)


def _cos_q3_roots(p: tuple[float, float, float], L1: float, L2: float, L3: float) -> list[float]:
    x, y, z = p
    K0 = x * x + y * y + z * z - L1 * L1 - L2 * L2 - L3 * L3
    a = 4.0 * L3 * L3 * (L2 * L2 - L1 * L1)
    b = -4.0 * K0 * L2 * L3 - 8.0 * L1 * L1 * L2 * L3
    d = K0 * K0 - 4.0 * L1 * L1 * L2 * L2 + 4.0 * L1 * L1 * x * x
    if abs(a) < 1e-15:
        return [] if abs(b) < 1e-15 else [-d / b]
    disc = b * b - 4.0 * a * d
    scale = max(b * b, abs(4.0 * a * d), 1e-30)
    if disc < 0.0:
        if disc < -1e-10 * scale:
            return []
        disc = 0.0
    r = math.sqrt(disc)
    return [(-b + r) / (2.0 * a), (-b - r) / (2.0 * a)]


def _candidates(
    p: tuple[float, float, float], L1: float, L2: float, L3: float, q1_hint: float
) -> list[FloatArray]:
    x, y, z = p
    sols: list[FloatArray] = []
    for c in _cos_q3_roots(p, L1, L2, L3):
        if c < -1.0 - 1e-9 or c > 1.0 + 1e-9:
            continue
        c = max(-1.0, min(1.0, c))
        for q3 in {math.acos(c), -math.acos(c)}:
            B = L2 + L3 * math.cos(q3)
            K0 = x * x + y * y + z * z - L1 * L1 - L2 * L2 - L3 * L3
            D = K0 - 2.0 * L2 * L3 * math.cos(q3)
            c2 = D / (2.0 * L1 * B)
            s2 = -x / B
            if abs(c2 * c2 + s2 * s2 - 1.0) > 1e-6:
                continue  # a root of the squared equation that the unsquared one does not have
            q2 = math.atan2(s2, c2)
            rho = L1 + B * math.cos(q2)
            h = L3 * math.sin(q3)
            u = -z
            if rho * rho + h * h < 1e-18:
                q1 = q1_hint
            else:
                q1 = math.atan2(rho * y - h * u, h * y + rho * u)
            sols.append(np.array([q1, q2, q3]))
    return sols


def _polish(q: FloatArray, target: FloatArray, arm: ArmConfig) -> FloatArray:
    """A few Newton steps: the closed form loses digits near cos q3 = +-1."""
    for _ in range(4):
        err = target - forward_kinematics(q, arm)
        if float(np.max(np.abs(err))) < 1e-13:
            break
        J = jacobian(q, arm)
        try:
            q = q + np.linalg.lstsq(J, err, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
    return q


def inverse_kinematics(
    p: FloatArray | tuple[float, float, float],
    arm: ArmConfig,
    q_near: FloatArray | tuple[float, float, float] | None = None,
) -> FloatArray:
    """Joint angles [rad] that put the end-effector at body point p [m].

    Among all analytic solutions within the joint limits, returns the one nearest `q_near`
    (nearest the zero pose when None). Raises `UnreachableError` if there is none.
    """
    target = np.asarray(p, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise UnreachableError(f"target must be three finite numbers, got {p!r}")
    L1, L2, L3 = arm.link_lengths_m
    rel = target - np.asarray(arm.pivot_body_m, dtype=float)
    near = np.zeros(3) if q_near is None else np.asarray(q_near, dtype=float)
    rel_t = (float(rel[0]), float(rel[1]), float(rel[2]))
    found: list[FloatArray] = []
    for q in _candidates(rel_t, L1, L2, L3, float(near[0])):
        q = _polish(q, target, arm)
        if float(np.max(np.abs(forward_kinematics(q, arm) - target))) > _FK_TOL_M:
            continue
        # q1 is a full revolution joint: try the equivalent angles as well.
        for k in (-1, 0, 1):
            qk = q.copy()
            qk[0] += 2.0 * math.pi * k
            qk[2] = (qk[2] + math.pi) % (2.0 * math.pi) - math.pi
            if within_limits(qk, arm):
                lims = arm.limits
                found.append(
                    np.array([min(max(v, lim.min_rad), lim.max_rad) for v, lim in zip(qk, lims, strict=True)])
                )
    if not found:
        dist = float(np.linalg.norm(rel))
        raise UnreachableError(
            f"point {tuple(round(float(v), 4) for v in target)} m is not reachable within the joint limits "
            f"(distance from pivot {dist:.3f} m, reach {arm.reach_m:.3f} m)"
        )
    return min(found, key=lambda q: float(np.sum((q - near) ** 2)))


def sample_joints(arm: ArmConfig, n: int, seed: int = 0) -> FloatArray:
    """n joint configurations drawn uniformly within the limits (seeded, so figures are reproducible)."""
    rng = np.random.default_rng(seed)
    lo = np.array([lim.min_rad for lim in arm.limits])
    hi = np.array([lim.max_rad for lim in arm.limits])
    out: FloatArray = lo + (hi - lo) * rng.random((n, 3))
    return out


def workspace(arm: ArmConfig, n: int, seed: int = 0) -> FloatArray:
    """n end-effector positions (n, 3) in the body frame, sampled within the joint limits [m]."""
    if n <= 0:
        raise ValueError("n must be positive")
    return forward_kinematics_batch(sample_joints(arm, n, seed), arm)


def pivots_separated(q1_right: float, q1_left: float, min_sep_rad: float) -> bool:
    """True when the two pivots on the shared ring gear keep at least `min_sep_rad` apart (with wrap)."""
    d = abs((q1_right - q1_left + math.pi) % (2.0 * math.pi) - math.pi)
    return d >= min_sep_rad


def chain_point_and_velocity(
    q: tuple[float, float, float],
    qdot: tuple[float, float, float],
    L1: float,
    L2: float,
    L3: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Position and velocity relative to the pivot of the chain point at lengths (L1, L2, L3) [m, m/s].

    Zeroing trailing lengths gives the intermediate joints: (L1, 0, 0) is the q2 joint, (L1, L2, 0) the
    elbow. Plain floats: the observer calls this on every arm sample.
    """
    q1, q2, q3 = q
    d1, d2, d3 = qdot
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    # Chain rule on x = -B s2, y = rho s1 + h c1, z = -rho c1 + h s1 (the rows of `jacobian`).
    dB = -L3 * s3 * d3
    drho = dB * c2 - B * s2 * d2
    dh = L3 * c3 * d3
    vx = -dB * s2 - B * c2 * d2
    vy = drho * s1 + rho * c1 * d1 + dh * c1 - h * s1 * d1
    vz = -drho * c1 + rho * s1 * d1 + dh * s1 + h * c1 * d1
    return (-B * s2, rho * s1 + h * c1, -rho * c1 + h * s1), (vx, vy, vz)


def link_points(q: FloatArray | tuple[float, float, float], arm: ArmConfig) -> FloatArray:
    """(3, 3): the q2 joint, the elbow and the end-effector in the body frame [m] (rows)."""
    L1, L2, L3 = arm.link_lengths_m
    qt = (float(q[0]), float(q[1]), float(q[2]))
    pivot = np.asarray(arm.pivot_body_m, dtype=float)
    rows = [
        chain_point_and_velocity(qt, (0.0, 0.0, 0.0), *lengths)[0]
        for lengths in ((L1, 0.0, 0.0), (L1, L2, 0.0), (L1, L2, L3))
    ]
    return np.asarray(np.array(rows) + pivot)
