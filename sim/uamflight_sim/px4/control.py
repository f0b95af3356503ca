"""PX4's multicopter cascade in scalar Python: position P -> velocity PID -> thrust vector -> attitude
(quaternion P, roll/pitch prioritised over yaw) -> rate PID -> normalized torque -> allocation.

Follows PX4-Autopilot's PositionControl.cpp, ControlMath::thrustToAttitude, AttitudeControl.cpp,
RateControl.cpp and ControlAllocationPseudoInverse (notes/pybullet-sitl.md section 4). Gains are the
real flight log's. The rate gains are in PX4's *normalized* torque: the allocation is scaled like
PX4's (same scale on roll and pitch = the larger of the two column norms, yaw by its column max), and
the normalized torque is turned into N m with the app's rotor geometry and the thrust per command, so
a normalized roll torque of 1 is what the four motors at +-0.707 command produce (10.9 N m here).
All frames NED / FRD; quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uamflight.config.vehicle import VehicleConfig
from uamflight.model.frames import quat_mul
from uamflight.model.rotors import max_thrust_n, mixer

G = 9.81
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Px4Params:
    """PX4 parameters (names in comments); defaults from the real hover log of 2025-08-26."""

    xy_p: float = 1.1  # MPC_XY_P [1/s]
    z_p: float = 1.0  # MPC_Z_P
    xy_vel_p: float = 2.6  # MPC_XY_VEL_P_ACC [m/s^2 per m/s]
    xy_vel_i: float = 0.4  # MPC_XY_VEL_I_ACC
    xy_vel_d: float = 0.35  # MPC_XY_VEL_D_ACC
    z_vel_p: float = 4.0  # MPC_Z_VEL_P_ACC
    z_vel_i: float = 2.0  # MPC_Z_VEL_I_ACC
    z_vel_d: float = 0.0  # MPC_Z_VEL_D_ACC
    xy_vel_max: float = 12.0  # MPC_XY_VEL_MAX [m/s]
    z_vel_max_up: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_max_dn: float = 1.5  # MPC_Z_VEL_MAX_DN
    tilt_max_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    thr_hover: float = 0.5  # MPC_THR_HOVER
    thr_min: float = 0.12  # MPC_THR_MIN
    thr_max: float = 1.0  # MPC_THR_MAX
    thr_xy_marg: float = 0.3  # MPC_THR_XY_MARG
    roll_p: float = 6.5  # MC_ROLL_P
    pitch_p: float = 6.5  # MC_PITCH_P
    yaw_p: float = 3.5  # MC_YAW_P
    yaw_weight: float = 0.4  # MC_YAW_WEIGHT
    rate_max_rp: float = math.radians(220.0)  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX
    rate_max_y: float = math.radians(200.0)  # MC_YAWRATE_MAX
    rate_p: tuple[float, float, float] = (0.055, 0.106, 0.138)  # MC_*RATE_P
    rate_i: tuple[float, float, float] = (0.076, 0.138, 0.148)  # MC_*RATE_I
    rate_d: tuple[float, float, float] = (0.0014, 0.0017, 0.0)  # MC_*RATE_D
    rate_int_lim: tuple[float, float, float] = (0.3, 0.3, 0.3)  # MC_*R_INT_LIM
    #: Retune of the rate loop for the simulated vehicle (multiplies P, I, D per axis), see module doc.
    rate_gain_scale: tuple[float, float, float] = (3.0, 1.5, 3.0)
    gyro_cutoff_hz: float = 40.0  # IMU_GYRO_CUTOFF
    dgyro_cutoff_hz: float = 20.0  # IMU_DGYRO_CUTOFF
    yaw_tq_cutoff_hz: float = 10.0  # MC_YAW_TQ_CUTOFF (PX4 2 Hz; retuned, see the module doc)


def _lpf_alpha(cutoff_hz: float, dt_s: float) -> float:
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)


def quat_conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def dcm_z(q: Quat) -> tuple[float, float, float]:
    """Third column of R(q): the body z axis in the world."""
    w, x, y, z = q
    return (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))


def quat_between(u: tuple[float, float, float], v: tuple[float, float, float]) -> Quat:
    """Shortest rotation taking unit vector u to v (matrix::Quaternion(v1, v2))."""
    cx = u[1] * v[2] - u[2] * v[1]
    cy = u[2] * v[0] - u[0] * v[2]
    cz = u[0] * v[1] - u[1] * v[0]
    d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    w = d + math.sqrt((u[0] ** 2 + u[1] ** 2 + u[2] ** 2) * (v[0] ** 2 + v[1] ** 2 + v[2] ** 2))
    if w < 1e-9:  # opposite vectors: any perpendicular axis
        return (0.0, 1.0, 0.0, 0.0)
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


class Allocator:
    """Normalized [thrust, roll, pitch, yaw] -> motor commands (0..1), PX4's normalization."""

    def __init__(self, vehicle: VehicleConfig) -> None:
        M = mixer(vehicle)  # (n, 4): [thrust_up_n, Mx, My, Mz] -> rotor thrusts [N]
        t_max = max_thrust_n(vehicle.thrust)
        U = M / t_max  # commands per N / per N m (linear thrust model)
        n = U.shape[0]
        nz = [int(np.sum(np.abs(U[:, j]) > 1e-6)) for j in (1, 2)]
        s_rp = max(math.sqrt(float(np.sum(U[:, j] ** 2)) / (nz[k] / 2.0)) for k, j in enumerate((1, 2)))
        s_y = float(np.max(U[:, 3]))
        s_t = float(np.sum(U[:, 0])) / n  # collective 1 -> every motor at (about) 1
        self.torque_scale_nm = (1.0 / s_rp, 1.0 / s_rp, 1.0 / s_y)  # N m per normalized unit
        self.thrust_scale_n = 1.0 / s_t  # N of collective per normalized unit
        self.quadratic = vehicle.thrust.kind == "quadratic"
        scales = (s_t, s_rp, s_rp, s_y)
        self.cols = tuple(tuple(float(U[i, j] / scales[j]) for j in range(4)) for i in range(n))
        self.n = n
        self.yaw_sat = 0

    def allocate(self, thrust: float, tx: float, ty: float, tz: float) -> list[float]:
        """PX4's sequential desaturation, simplified: thrust and roll/pitch first (shift the collective
        to fit 0..1), then yaw, scaled down until no motor leaves 0..1 (yaw has the lowest priority).
        `yaw_sat` is +1/-1 when the yaw demand was cut (the rate loop's anti-windup uses it)."""
        cols = self.cols
        u = [c[0] * thrust + c[1] * tx + c[2] * ty + c[3] * tz for c in cols]
        if min(u) >= 0.0 and max(u) <= 1.0:  # the common case: nothing saturates
            self.yaw_sat = 0
            return [math.sqrt(v) for v in u] if self.quadratic else u
        u = [c[0] * thrust + c[1] * tx + c[2] * ty for c in cols]
        hi = max(u)
        lo = min(u)
        if hi > 1.0 and lo > 0.0:
            shift = min(hi - 1.0, lo)
            u = [v - shift for v in u]
        elif lo < 0.0 and hi < 1.0 and thrust > 0.0:
            shift = min(-lo, 1.0 - hi)
            u = [v + shift for v in u]
        k = 1.0
        for v, c in zip(u, cols, strict=True):
            dy = c[3] * tz
            if v + k * dy > 1.0 and dy > 0.0:
                k = max(0.0, (1.0 - v) / dy) if v < 1.0 else 0.0
            elif v + k * dy < 0.0 and dy < 0.0:
                k = max(0.0, -v / dy) if v > 0.0 else 0.0
        self.yaw_sat = 0 if k >= 1.0 else (1 if tz > 0.0 else -1)
        u = [v + k * c[3] * tz for v, c in zip(u, cols, strict=True)]
        if self.quadratic:  # thrust ~ u^2 on a quadratic rotor: command the square root
            return [math.sqrt(v) if v > 0.0 else 0.0 for v in u]
        return [0.0 if v < 0.0 else (1.0 if v > 1.0 else v) for v in u]


class PositionControl:
    """PX4 PositionControl::update (NED). Inputs at 50 Hz; output thrust vector (normalized, NED)."""

    def __init__(self, prm: Px4Params) -> None:
        self.p = prm
        self.reset()

    def reset(self) -> None:
        self.vz_up_max = self.p.z_vel_max_up  # the takeoff lowers it to its climb speed
        self.vel_int = [0.0, 0.0, 0.0]
        self.thr_sp = (0.0, 0.0, -self.p.thr_hover)

    def update(
        self,
        dt: float,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        acc: tuple[float, float, float],
        pos_sp: tuple[float, float, float] | None,
        vel_ff: tuple[float, float, float],
        freeze_xy_int: bool,
    ) -> tuple[float, float, float]:
        p = self.p
        vx, vy, vz = vel_ff
        if pos_sp is not None:  # a NaN axis is velocity-controlled only (PX4: "NAN is not set")
            if not math.isnan(pos_sp[0]):
                vx += p.xy_p * (pos_sp[0] - pos[0])
                vy += p.xy_p * (pos_sp[1] - pos[1])
            if not math.isnan(pos_sp[2]):
                vz += p.z_p * (pos_sp[2] - pos[2])
        vh = math.hypot(vx, vy)
        if vh > p.xy_vel_max:
            vx, vy = vx * p.xy_vel_max / vh, vy * p.xy_vel_max / vh
        vz = min(max(vz, -self.vz_up_max), p.z_vel_max_dn)
        ex, ey, ez = vx - vel[0], vy - vel[1], vz - vel[2]
        vi = self.vel_int
        ax = p.xy_vel_p * ex + vi[0] - p.xy_vel_d * acc[0]
        ay = p.xy_vel_p * ey + vi[1] - p.xy_vel_d * acc[1]
        az = p.z_vel_p * ez + vi[2] - p.z_vel_d * acc[2]
        # Thrust direction from the acceleration, tilt-limited (PositionControl::_accelerationControl).
        bx, by, bz = -ax, -ay, G
        n = math.sqrt(bx * bx + by * by + bz * bz)
        bx, by, bz = bx / n, by / n, bz / n
        tilt = math.acos(max(-1.0, min(1.0, bz)))
        if tilt > p.tilt_max_rad:
            h = math.hypot(bx, by)
            bx, by, bz = (
                bx / h * math.sin(p.tilt_max_rad),
                by / h * math.sin(p.tilt_max_rad),
                math.cos(p.tilt_max_rad),
            )
        coll = az * (p.thr_hover / G) - p.thr_hover
        coll /= bz
        coll = min(coll, -p.thr_min)
        tx, ty, tz = bx * coll, by * coll, bz * coll
        # Vertical anti-windup, then vertical priority with a horizontal margin.
        if (tz >= -p.thr_min and ez >= 0.0) or (tz <= -p.thr_max and ez <= 0.0):
            ez = 0.0
        txy = math.hypot(tx, ty)
        alloc_h = min(txy, p.thr_xy_marg)
        tz = max(tz, -math.sqrt(p.thr_max**2 - alloc_h**2))
        txy_max_sq = p.thr_max**2 - tz * tz
        txy_max = math.sqrt(txy_max_sq) if txy_max_sq > 0.0 else 0.0
        if txy > txy_max:
            tx, ty = tx / txy * txy_max, ty / txy * txy_max
        # Tracking anti-windup horizontally.
        k = G / p.thr_hover
        px, py = tx * k, ty * k
        arw = 2.0 / p.xy_vel_p
        if ax * ax + ay * ay > px * px + py * py:
            ex -= arw * (ax - px)
            ey -= arw * (ay - py)
        if not freeze_xy_int:
            vi[0] += ex * p.xy_vel_i * dt
            vi[1] += ey * p.xy_vel_i * dt
        vi[2] += ez * p.z_vel_i * dt
        vi[2] = min(abs(vi[2]), G) * (1.0 if vi[2] >= 0.0 else -1.0)
        self.thr_sp = (tx, ty, tz)
        return self.thr_sp


def thrust_to_attitude(thr: tuple[float, float, float], yaw_sp: float) -> tuple[Quat, float]:
    """ControlMath::thrustToAttitude: attitude setpoint and collective thrust (>= 0, normalized)."""
    tx, ty, tz = thr
    n = math.sqrt(tx * tx + ty * ty + tz * tz)
    if n < 1e-9:
        bz = (0.0, 0.0, 1.0)
    else:
        bz = (-tx / n, -ty / n, -tz / n)
    yc = (-math.sin(yaw_sp), math.cos(yaw_sp), 0.0)
    bx = (yc[1] * bz[2] - yc[2] * bz[1], yc[2] * bz[0] - yc[0] * bz[2], yc[0] * bz[1] - yc[1] * bz[0])
    if bz[2] < 0.0:
        bx = (-bx[0], -bx[1], -bx[2])
    m = math.sqrt(bx[0] ** 2 + bx[1] ** 2 + bx[2] ** 2)
    bx = (bx[0] / m, bx[1] / m, bx[2] / m)
    by = (bz[1] * bx[2] - bz[2] * bx[1], bz[2] * bx[0] - bz[0] * bx[2], bz[0] * bx[1] - bz[1] * bx[0])
    return _matrix_to_quat(bx, by, bz), n


def _matrix_to_quat(c0: tuple[float, ...], c1: tuple[float, ...], c2: tuple[float, ...]) -> Quat:
    """Quaternion (w >= 0) of the rotation matrix with columns c0, c1, c2 (Shepperd; scalar, fast)."""
    m00, m10, m20 = c0
    m01, m11, m21 = c1
    m02, m12, m22 = c2
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2.0
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2.0
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = math.sqrt(1.0 + m22 - m00 - m11) * 2.0
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


class AttitudeControl:
    """AttitudeControl::update: rate setpoint from the quaternion error, yaw de-weighted."""

    def __init__(self, prm: Px4Params) -> None:
        self.p = prm
        self.gain = (prm.roll_p, prm.pitch_p, prm.yaw_p / prm.yaw_weight)

    def update(self, q: Quat, qd: Quat) -> tuple[float, float, float]:
        qw, qx, qy, qz = q
        # Body z axes of the estimate and the setpoint (third columns of R).
        ez = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
        ezd = dcm_z(qd)
        qd_red = quat_between(ez, ezd)
        if abs(qd_red[1]) > 1 - 1e-5 or abs(qd_red[2]) > 1 - 1e-5:
            qd_red = qd
        else:
            qd_red = quat_mul(qd_red, q)
        rw, rx, ry, rz = qd_red
        # q_mix = qd_red^-1 * qd: the yaw left after the tilt; de-weighted by MC_YAW_WEIGHT.
        qm = quat_mul((rw, -rx, -ry, -rz), qd)
        if qm[0] < 0.0:
            qm = (-qm[0], -qm[1], -qm[2], -qm[3])
        w0 = 1.0 if qm[0] > 1.0 else qm[0]
        w3 = 1.0 if qm[3] > 1.0 else (-1.0 if qm[3] < -1.0 else qm[3])
        yw = self.p.yaw_weight
        qd = quat_mul(qd_red, (math.cos(yw * math.acos(w0)), 0.0, 0.0, math.sin(yw * math.asin(w3))))
        qe = quat_mul((qw, -qx, -qy, -qz), qd)
        s = 2.0 if qe[0] >= 0.0 else -2.0
        g0, g1, g2 = self.gain
        lim_rp, lim_y = self.p.rate_max_rp, self.p.rate_max_y
        a = s * qe[1] * g0
        b = s * qe[2] * g1
        c = s * qe[3] * g2
        return (
            lim_rp if a > lim_rp else (-lim_rp if a < -lim_rp else a),
            lim_rp if b > lim_rp else (-lim_rp if b < -lim_rp else b),
            lim_y if c > lim_y else (-lim_y if c < -lim_y else c),
        )


class RateControl:
    """RateControl::update with PX4's gyro and D-term low-pass filters (normalized torque out)."""

    def __init__(self, prm: Px4Params, dt_s: float) -> None:
        self.p = prm
        self.dt = dt_s
        self.a_gyro = _lpf_alpha(prm.gyro_cutoff_hz, dt_s)
        self.a_d = _lpf_alpha(prm.dgyro_cutoff_hz, dt_s)
        self.a_yaw = _lpf_alpha(prm.yaw_tq_cutoff_hz, dt_s)
        self.reset()

    def reset(self) -> None:
        self.w = [0.0, 0.0, 0.0]
        self.w_prev = [0.0, 0.0, 0.0]
        self.dw = [0.0, 0.0, 0.0]
        self.integ = [0.0, 0.0, 0.0]
        self.yaw_tq = 0.0

    def update(
        self,
        gyro: tuple[float, float, float],
        rate_sp: tuple[float, float, float],
        integrate: bool,
        yaw_sat: int = 0,
    ) -> tuple[float, float, float]:
        """One update; `yaw_sat` (+1/-1) stops the yaw integrator in the saturated direction (PX4)."""
        p = self.p
        ag, ad, dt = self.a_gyro, self.a_d, self.dt
        w, wp, dw, ii = self.w, self.w_prev, self.dw, self.integ
        out = [0.0, 0.0, 0.0]
        inv_lim = 1.0 / math.radians(400.0)
        kp, ki, kd, ks, il = p.rate_p, p.rate_i, p.rate_d, p.rate_gain_scale, p.rate_int_lim
        for i in (0, 1, 2):  # small fixed loop: per-axis scalar math (numpy would cost more)
            wi = w[i] + ag * (gyro[i] - w[i])
            w[i] = wi
            dw[i] += ad * ((wi - wp[i]) / dt - dw[i])
            wp[i] = wi
            e = rate_sp[i] - wi
            k = ks[i]
            out[i] = k * (kp[i] * e - kd[i] * dw[i]) + ii[i]
            if integrate and not (i == 2 and yaw_sat * e > 0.0):
                f = e * inv_lim
                f = 1.0 - f * f
                if f > 0.0:
                    v = ii[i] + f * k * ki[i] * e * dt
                    ii[i] = il[i] if v > il[i] else (-il[i] if v < -il[i] else v)
        self.yaw_tq += self.a_yaw * (out[2] - self.yaw_tq)
        x, y, z = out[0], out[1], self.yaw_tq
        return (
            1.0 if x > 1.0 else (-1.0 if x < -1.0 else x),
            1.0 if y > 1.0 else (-1.0 if y < -1.0 else y),
            1.0 if z > 1.0 else (-1.0 if z < -1.0 else z),
        )
