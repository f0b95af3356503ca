"""Momentum-based external torque observer on the body (notes A2, A6), driven by sample timestamps.

With L = I w + h_arm the angular momentum about the system CoM c(q), body FRD, the body obeys
dL/dt = tau_u(c) - w x L + tau_ext, tau_u(c) = tau_u(0) - c x F_thrust. Per gyro interval dt the observer
forms the interval-mean torque residual

    y_k = (L_k - L_{k-1}) / dt - mean(tau_u(c)) + (g_k + g_{k-1}) / 2,   g = w x L,

and filters it with the exact first-order step r_k = e^(-K dt) r_{k-1} + (1 - e^(-K dt)) y_k, so r follows
K / (s + K) tau_ext at any sample rate (the seed summed without dt, notes A7). Motor commands are held
between samples; with the lag model the rotor wrench relaxes toward the held command with time constant
T, and its exact interval mean is used. Arm links are point masses at their link midpoints (their own
rotational inertia is neglected); the body inertia is the configured one, arms in the probing pose.
"""

from __future__ import annotations

import math
from operator import mul
from typing import TYPE_CHECKING, Any

import numpy as np

from uamflight.model.frames import FloatArray
from uamflight.model.rotors import allocation_matrix

if TYPE_CHECKING:
    from uamflight.config.mission import ObserverConfig
    from uamflight.config.vehicle import ArmConfig, VehicleConfig

Vec3f = tuple[float, float, float]
_ZERO3: Vec3f = (0.0, 0.0, 0.0)
# Segments of the vectorized recursion span at most this much log-decay, so 1 / prod(a) stays finite.
_SEGMENT_LOG_DECAY = 100.0


class _Geometry:
    """Everything the hot path needs, precomputed as plain floats."""

    def __init__(self, vehicle: VehicleConfig) -> None:
        inertia = vehicle.inertia_kg_m2
        self.inertia = tuple(float(inertia[i][j]) for i in range(3) for j in range(3))
        N = allocation_matrix(vehicle)  # [force; moment] about the body origin per newton
        self.wrench_rows = tuple(tuple(float(v) for v in row) for row in N)
        self.n_rotors = N.shape[1]
        self.linear = vehicle.thrust.kind == "linear"
        self.k_linear = vehicle.thrust.thrust_per_command_n
        self.k_quad = vehicle.thrust.kf_n_s2_rad2 * vehicle.thrust.max_rotor_speed_rad_s**2
        self.total_mass = vehicle.total_mass_kg
        ox, oy, oz = vehicle.com_offset_body_m
        m = vehicle.body_mass_kg
        self.body_first_moment = (m * ox, m * oy, m * oz)
        self.arms: tuple[ArmConfig, ArmConfig] = (vehicle.arms["right"], vehicle.arms["left"])


def _arm_terms(
    arm: ArmConfig, q1: Any, q2: Any, q3: Any, d1: Any, d2: Any, d3: Any, sin: Any, cos: Any
) -> Any:
    """(sum m r, sum m r x v) of one arm's link midpoints about the body origin, as two triples.

    The q2 joint (a), the elbow (b) and the end-effector (e) of `chain_point_and_velocity`, unrolled so the
    trig is taken once. Generic over floats (math.sin) and arrays (np.sin): one formula for both paths.
    """
    L1, L2, L3 = arm.link_lengths_m
    s1, c1, s2, c2, s3, c3 = sin(q1), cos(q1), sin(q2), cos(q2), sin(q3), cos(q3)
    ay, az, avy, avz = L1 * s1, -L1 * c1, L1 * c1 * d1, L1 * s1 * d1
    rho_b = L1 + L2 * c2
    drho_b = -L2 * s2 * d2
    bx, by, bz = -L2 * s2, rho_b * s1, -rho_b * c1
    bvx, bvy, bvz = -L2 * c2 * d2, drho_b * s1 + rho_b * c1 * d1, -drho_b * c1 + rho_b * s1 * d1
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    dB = -L3 * s3 * d3
    drho = dB * c2 - B * s2 * d2
    dh = L3 * c3 * d3
    ex, ey, ez = -B * s2, rho * s1 + h * c1, -rho * c1 + h * s1
    evx = -dB * s2 - B * c2 * d2
    evy = drho * s1 + (rho * d1) * c1 + dh * c1 - (h * d1) * s1
    evz = -drho * c1 + (rho * d1) * s1 + dh * s1 + (h * d1) * c1
    m1, m2, m3 = arm.link_masses_kg
    px, py, pz = arm.pivot_body_m
    mrx = mry = mrz = hx = hy = hz = 0.0
    links = (
        (m1, 0.0, 0.5 * ay, 0.5 * az, 0.0, 0.5 * avy, 0.5 * avz),
        (m2, 0.5 * bx, 0.5 * (ay + by), 0.5 * (az + bz), 0.5 * bvx, 0.5 * (avy + bvy), 0.5 * (avz + bvz)),
        (m3, 0.5 * (bx + ex), 0.5 * (by + ey), 0.5 * (bz + ez), 0.5 * (bvx + evx), 0.5 * (bvy + evy),
         0.5 * (bvz + evz)),
    )  # fmt: skip
    for m, rx, ry, rz, vx, vy, vz in links:
        rx, ry, rz = rx + px, ry + py, rz + pz
        mrx = mrx + m * rx
        mry = mry + m * ry
        mrz = mrz + m * rz
        hx = hx + m * (ry * vz - rz * vy)
        hy = hy + m * (rz * vx - rx * vz)
        hz = hz + m * (rx * vy - ry * vx)
    return (mrx, mry, mrz), (hx, hy, hz)


class MomentumObserver:
    """Scalar, per-sample observer: `set_motors` / `set_arms` hold inputs, `update` takes each gyro sample."""

    __slots__ = (
        "_I", "_K", "_L_prev", "_W_prev", "_arm_comp", "_bias", "_bias_count", "_bias_on", "_bias_sum",
        "_bias_t0", "_bias_window", "_c", "_dt_cache", "_g_prev", "_geo", "_h", "_init", "_lag_T",
        "_max_gap", "_r", "_t_prev", "_tau", "_wc", "bias_enabled",
    )  # fmt: skip

    def __init__(self, vehicle: VehicleConfig, cfg: ObserverConfig) -> None:
        self._geo = _Geometry(vehicle)
        self._I = self._geo.inertia
        self._K = cfg.gain_rad_s
        self._lag_T = cfg.motor_lag.time_constant_s if cfg.motor_lag.enabled else 0.0
        self._arm_comp = cfg.arm_compensation
        self.bias_enabled = cfg.bias_calibration.enabled
        self._bias_window = cfg.bias_calibration.window_s
        self._max_gap = cfg.max_gap_s
        self._wc: tuple[float, ...] = (0.0,) * 6
        self._c: Vec3f = _ZERO3
        self._h: Vec3f = _ZERO3
        if self._arm_comp:
            self._c = self._com((0.0, 0.0, 0.0))
        self._bias: Vec3f = _ZERO3
        self.reset()

    @classmethod
    def from_config(cls, vehicle: VehicleConfig, cfg: ObserverConfig) -> MomentumObserver:
        return cls(vehicle, cfg)

    def reset(self) -> None:
        """Forget the filter state (the next sample initialises again); inputs and the bias are kept."""
        self._init = False
        self._t_prev = 0.0
        self._L_prev: Vec3f = _ZERO3
        self._g_prev: Vec3f = _ZERO3
        self._W_prev: tuple[float, ...] = self._wc
        self._r: Vec3f = _ZERO3
        self._tau: Vec3f = (-self._bias[0], -self._bias[1], -self._bias[2])
        self._dt_cache = (-1.0, 0.0, 0.0, 0.0)  # dt, e^(-K dt), e^(-dt/T), T (1 - e^(-dt/T)) / dt
        self._bias_on = False
        self._bias_sum = [0.0, 0.0, 0.0]
        self._bias_count = 0
        self._bias_t0: float | None = None

    @property
    def tau_hat(self) -> Vec3f:
        """Latest bias-subtracted external torque estimate, body FRD [N m]."""
        return self._tau

    @property
    def bias(self) -> Vec3f:
        return self._bias

    def begin_bias(self) -> None:
        """Start averaging the raw residual (the vehicle holds a pose; at most `window_s` is used)."""
        self._bias_on = self.bias_enabled
        self._bias_sum = [0.0, 0.0, 0.0]
        self._bias_count = 0
        self._bias_t0 = None

    def end_bias(self) -> Vec3f:
        """Stop averaging and subtract the mean from now on; with no sample averaged the old bias stays."""
        if self._bias_on and self._bias_count > 0:
            n = float(self._bias_count)
            s = self._bias_sum
            self._bias = (s[0] / n, s[1] / n, s[2] / n)
            r = self._r
            self._tau = (r[0] - self._bias[0], r[1] - self._bias[1], r[2] - self._bias[2])
        self._bias_on = False
        return self._bias

    def _com(self, first_moment_arms: Vec3f) -> Vec3f:
        bx, by, bz = self._geo.body_first_moment
        M = self._geo.total_mass
        return (
            (bx + first_moment_arms[0]) / M,
            (by + first_moment_arms[1]) / M,
            (bz + first_moment_arms[2]) / M,
        )

    def set_motors(self, t_s: float, u: tuple[float, ...]) -> None:
        """Latest normalized motor commands (vehicle rotor order), held until the next call."""
        geo = self._geo
        if len(u) != geo.n_rotors:
            raise ValueError(f"expected {geo.n_rotors} motor commands, got {len(u)}")
        if not all(math.isfinite(v) for v in u):
            return  # a garbled sample: keep the previous commands
        uc = [0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u]
        f = [geo.k_linear * v for v in uc] if geo.linear else [geo.k_quad * v * v for v in uc]
        self._wc = tuple([sum(map(mul, row, f)) for row in geo.wrench_rows])

    def set_arms(
        self, t_s: float, q_right: Vec3f, qdot_right: Vec3f, q_left: Vec3f, qdot_left: Vec3f
    ) -> None:
        """Latest joint angles [rad] and rates [rad/s] of both arms, held until the next call."""
        if not self._arm_comp:
            return
        right, left = self._geo.arms
        sin, cos = math.sin, math.cos
        mr_r, h_r = _arm_terms(right, *q_right, *qdot_right, sin, cos)
        mr_l, h_l = _arm_terms(left, *q_left, *qdot_left, sin, cos)
        vals = (*mr_r, *h_r, *mr_l, *h_l)
        if not all(math.isfinite(v) for v in vals):
            return
        self._c = self._com((mr_r[0] + mr_l[0], mr_r[1] + mr_l[1], mr_r[2] + mr_l[2]))
        self._h = (h_r[0] + h_l[0], h_r[1] + h_l[1], h_r[2] + h_l[2])

    def update(self, t_s: float, wx: float, wy: float, wz: float) -> Vec3f:
        """One gyro sample [rad/s] at t_s [s]; returns tau_hat, body FRD [N m]. The first call initialises."""
        if not (math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            return self._tau
        I = self._I  # noqa: E741 (the paper's symbol)
        h = self._h
        Lx = I[0] * wx + I[1] * wy + I[2] * wz + h[0]
        Ly = I[3] * wx + I[4] * wy + I[5] * wz + h[1]
        Lz = I[6] * wx + I[7] * wy + I[8] * wz + h[2]
        gx = wy * Lz - wz * Ly
        gy = wz * Lx - wx * Lz
        gz = wx * Ly - wy * Lx
        wc = self._wc
        if not self._init:
            self._init = True
            self._t_prev = t_s
            self._L_prev = (Lx, Ly, Lz)
            self._g_prev = (gx, gy, gz)
            self._W_prev = wc  # motors assumed settled on the held command
            return self._tau
        dt = t_s - self._t_prev
        if not dt > 0.0:
            return self._tau  # duplicate or out-of-order sample
        if dt > self._max_gap:
            # Unknown what happened in the gap: re-reference the momentum, keep the estimate.
            self._t_prev = t_s
            self._L_prev = (Lx, Ly, Lz)
            self._g_prev = (gx, gy, gz)
            self._W_prev = wc
            return self._tau
        cache = self._dt_cache
        if dt == cache[0]:
            a, am, mean_w = cache[1], cache[2], cache[3]
        else:
            a = math.exp(-self._K * dt)
            T = self._lag_T
            if T > 0.0:
                am = math.exp(-dt / T)
                mean_w = T * (1.0 - am) / dt
            else:
                am = mean_w = 0.0
            self._dt_cache = (dt, a, am, mean_w)
        Wp = self._W_prev
        # Exact mean and end value of the lagged wrench over the interval (command held).
        Fx = wc[0] + (Wp[0] - wc[0]) * mean_w
        Fy = wc[1] + (Wp[1] - wc[1]) * mean_w
        Fz = wc[2] + (Wp[2] - wc[2]) * mean_w
        Mx = wc[3] + (Wp[3] - wc[3]) * mean_w
        My = wc[4] + (Wp[4] - wc[4]) * mean_w
        Mz = wc[5] + (Wp[5] - wc[5]) * mean_w
        if am > 0.0:
            self._W_prev = (
                wc[0] + (Wp[0] - wc[0]) * am,
                wc[1] + (Wp[1] - wc[1]) * am,
                wc[2] + (Wp[2] - wc[2]) * am,
                wc[3] + (Wp[3] - wc[3]) * am,
                wc[4] + (Wp[4] - wc[4]) * am,
                wc[5] + (Wp[5] - wc[5]) * am,
            )
        else:
            self._W_prev = wc
        cx, cy, cz = self._c
        # tau_u about the CoM: rotor moments about the origin minus c x F.
        Mx -= cy * Fz - cz * Fy
        My -= cz * Fx - cx * Fz
        Mz -= cx * Fy - cy * Fx
        Lp = self._L_prev
        gp = self._g_prev
        b = 1.0 - a
        r = self._r
        rx = a * r[0] + b * ((Lx - Lp[0]) / dt - Mx + 0.5 * (gx + gp[0]))
        ry = a * r[1] + b * ((Ly - Lp[1]) / dt - My + 0.5 * (gy + gp[1]))
        rz = a * r[2] + b * ((Lz - Lp[2]) / dt - Mz + 0.5 * (gz + gp[2]))
        self._r = (rx, ry, rz)
        self._t_prev = t_s
        self._L_prev = (Lx, Ly, Lz)
        self._g_prev = (gx, gy, gz)
        if self._bias_on:
            if self._bias_t0 is None:
                self._bias_t0 = t_s
            if t_s - self._bias_t0 <= self._bias_window:
                s = self._bias_sum
                s[0] += rx
                s[1] += ry
                s[2] += rz
                self._bias_count += 1
        bias = self._bias
        self._tau = (rx - bias[0], ry - bias[1], rz - bias[2])
        return self._tau


# --- vectorized replay --------------------------------------------------------------------------------


def _linear_recurrence(a: FloatArray, b: FloatArray, x0: FloatArray) -> FloatArray:
    """x_k = a_k x_{k-1} + b_k (x_{-1} = x0), a (n,), b (n, m), by cumulative products over segments."""
    n = a.shape[0]
    out = np.empty_like(b)
    if n == 0:
        return out
    cum = np.cumsum(-np.log(np.maximum(a, 1e-300)))
    x = x0
    s = 0
    while s < n:
        x = a[s] * x + b[s]
        out[s] = x
        e = int(np.searchsorted(cum, cum[s] + _SEGMENT_LOG_DECAY, side="right"))
        if e > s + 1:
            P = np.cumprod(a[s + 1 : e])[:, None]
            seg = P * (x + np.cumsum(b[s + 1 : e] / P, axis=0))
            out[s + 1 : e] = seg
            x = seg[-1]
        s = max(e, s + 1)
    return out


def _held_columns(X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distinct consecutive columns of X (d, n) and each column's run index (held samples repeat)."""
    change = np.empty(X.shape[1], dtype=bool)
    change[0] = True
    np.any(X[:, 1:] != X[:, :-1], axis=0, out=change[1:])
    run = np.cumsum(change) - 1
    return X[:, change], run


def replay(
    vehicle: VehicleConfig,
    cfg: ObserverConfig,
    t_s: FloatArray,
    omega_rad_s: FloatArray,
    u: FloatArray,
    arms: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
    bias_nm: Vec3f = _ZERO3,
) -> FloatArray:
    """The observer over a recorded batch: tau_hat (n, 3) [N m], equal to the scalar path to round-off.

    `u` (n, m) is the command held at each gyro sample; `arms` = (q_right, qdot_right, q_left, qdot_left),
    each (n, 3), the arm state held at each sample (None: the arms never reported). Samples the scalar
    path skips (non-finite gyro, non-increasing time) repeat the previous output here too.
    """
    t = np.asarray(t_s, dtype=float)
    w = np.asarray(omega_rad_s, dtype=float)
    U = np.asarray(u, dtype=float)
    geo = _Geometry(vehicle)
    n = t.shape[0]
    if w.shape != (n, 3) or U.shape != (n, geo.n_rotors):
        raise ValueError(
            f"shapes: t {t.shape}, omega {w.shape} (want (n, 3)), u {U.shape} (want (n, {geo.n_rotors}))"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(U))):
        raise ValueError("t_s and u must be finite")
    bias = np.asarray(bias_nm, dtype=float)
    if n == 0:
        return np.zeros((0, 3))
    finite = np.all(np.isfinite(w), axis=1)
    tt = np.where(finite, t, -np.inf)
    prev_max = np.empty(n)
    prev_max[0] = -np.inf
    np.maximum.accumulate(tt[:-1], out=prev_max[1:])
    keep = finite & (t > prev_max)
    all_kept = bool(np.all(keep))
    idx = np.flatnonzero(keep)
    k = idx.size
    if k == 0:
        return np.tile(-bias, (n, 1))
    if not all_kept:
        t, w, U = t[idx], w[idx], U[idx]
    # Commands and arm states are held between their own, slower samples: compute once per distinct row.
    U_cols, U_run = _held_columns(np.ascontiguousarray(U.T))
    uc = np.clip(U_cols, 0.0, 1.0)
    f = geo.k_linear * uc if geo.linear else geo.k_quad * uc * uc
    Wc = (np.asarray(geo.wrench_rows) @ f)[:, U_run]  # (6, k)
    c_body = np.asarray(geo.body_first_moment) / geo.total_mass
    if not cfg.arm_compensation:
        c, h = np.zeros((3, 1)), np.zeros((3, 1))
    elif arms is None:
        c, h = c_body[:, None], np.zeros((3, 1))
    else:
        parts = [np.asarray(x, dtype=float) for x in arms]
        if any(x.shape != (n, 3) for x in parts):
            raise ValueError("arm arrays must be (n, 3) each")
        A = np.concatenate([x.T for x in parts], axis=0)  # (12, n)
        if not np.all(np.isfinite(A)):
            raise ValueError("arm arrays must be finite")
        A_cols, A_run = _held_columns(A if all_kept else A[:, idx])
        X = A_cols
        mr_r, h_r = (
            np.stack(v) for v in _arm_terms(geo.arms[0], X[0], X[1], X[2], X[3], X[4], X[5], np.sin, np.cos)
        )
        mr_l, h_l = (
            np.stack(v) for v in _arm_terms(geo.arms[1], X[6], X[7], X[8], X[9], X[10], X[11], np.sin, np.cos)
        )
        c = ((np.asarray(geo.body_first_moment)[:, None] + mr_r + mr_l) / geo.total_mass)[:, A_run]
        h = (h_r + h_l)[:, A_run]
    wT = np.ascontiguousarray(w.T)
    L = np.asarray(geo.inertia).reshape(3, 3) @ wT + h
    g = np.stack([wT[1] * L[2] - wT[2] * L[1], wT[2] * L[0] - wT[0] * L[2], wT[0] * L[1] - wT[1] * L[0]])
    dt = np.diff(t)
    gap = dt > cfg.max_gap_s
    T = cfg.motor_lag.time_constant_s if cfg.motor_lag.enabled else 0.0
    if T > 0.0:
        am = np.exp(-dt / T)
        mean_w = T * (1.0 - am) / dt
        a_full = np.concatenate([[0.0], np.where(gap, 0.0, am)])
        W = _linear_recurrence(a_full, ((1.0 - a_full) * Wc).T, np.zeros(6)).T
        Wm = Wc[:, 1:] + (W[:, :-1] - Wc[:, 1:]) * mean_w
    else:
        Wm = Wc[:, 1:]
    cx, cy, cz = (c[i, 1:] if c.shape[1] > 1 else c[i, 0] for i in range(3))
    tau_u = np.stack(
        [
            Wm[3] - (cy * Wm[2] - cz * Wm[1]),
            Wm[4] - (cz * Wm[0] - cx * Wm[2]),
            Wm[5] - (cx * Wm[1] - cy * Wm[0]),
        ]
    )
    y = (L[:, 1:] - L[:, :-1]) / dt - tau_u + 0.5 * (g[:, 1:] + g[:, :-1])
    a = np.where(gap, 1.0, np.exp(-cfg.gain_rad_s * dt))
    b = (np.where(gap, 0.0, 1.0 - a) * y).T
    r = np.zeros((k, 3))
    r[1:] = _linear_recurrence(a, b, np.zeros(3))
    if all_kept:
        return np.asarray(r - bias)
    # Forward-fill the skipped samples with the last estimate, as the scalar path returns it.
    pos = np.cumsum(keep) - 1
    filled = np.where(pos[:, None] >= 0, r[np.maximum(pos, 0)], 0.0)
    return np.asarray(filled - bias)
