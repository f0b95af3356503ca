"""Test plant for the observer: rigid-body attitude dynamics, PD attitude loop, mixer, motor lag.

Physics at 1 kHz (RK4 on attitude, body rates and rotor thrusts), the controller ZOH at 1 kHz, samples
for the observer at 250 Hz: the gyro and the command that was applied over the last physics step. The
arms can move on a prescribed trajectory: their CoM shift enters the rotor moments (tau_u - c x F) and
their relative momentum h enters the dynamics (I dw/dt = tau - w x (I w + h) - dh/dt). Translation is not
simulated: the observer only sees rotation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uamflight.config import VehicleConfig
from uamflight.model import rotors
from uamflight.model.arm import chain_point_and_velocity

G_M_S2 = 9.81
Vec3 = tuple[float, float, float]
ArmTraj = Callable[[float], tuple[Vec3, Vec3, Vec3, Vec3]]  # t -> (q_r, qd_r, q_l, qd_l)


@dataclass
class Samples:
    t_s: np.ndarray
    omega_rad_s: np.ndarray
    u: np.ndarray
    tau_ext_nm: np.ndarray
    roll_rad: np.ndarray
    arms: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def arm_com_and_momentum(
    vehicle: VehicleConfig, q_r: Vec3, qd_r: Vec3, q_l: Vec3, qd_l: Vec3
) -> tuple[np.ndarray, np.ndarray]:
    """Independent re-derivation of c(q) and h_arm (link midpoints) for the plant."""
    first = vehicle.body_mass_kg * np.asarray(vehicle.com_offset_body_m, dtype=float)
    h = np.zeros(3)
    for side, q, qd in (("right", q_r, qd_r), ("left", q_l, qd_l)):
        arm = vehicle.arms[side]
        L1, L2, L3 = arm.link_lengths_m
        ends = [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
        ends += [chain_point_and_velocity(q, qd, *ls) for ls in ((L1, 0.0, 0.0), (L1, L2, 0.0), (L1, L2, L3))]
        for i, m in enumerate(arm.link_masses_kg):
            r = 0.5 * (np.asarray(ends[i][0]) + np.asarray(ends[i + 1][0])) + np.asarray(arm.pivot_body_m)
            v = 0.5 * (np.asarray(ends[i][1]) + np.asarray(ends[i + 1][1]))
            first += m * r
            h += m * np.cross(r, v)
    return first / vehicle.total_mass_kg, h


class Plant:
    def __init__(
        self,
        vehicle: VehicleConfig,
        motor_tau_s: float = 0.04,
        omega_n_rad_s: float = 12.0,
        zeta: float = 0.8,
        arm_traj: ArmTraj | None = None,
    ) -> None:
        self.v = vehicle
        self.I = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        self.I_inv = np.linalg.inv(self.I)
        self.N = rotors.allocation_matrix(vehicle)
        self.mixer = rotors.mixer(vehicle)
        self.T = motor_tau_s
        self.kp = omega_n_rad_s**2
        self.kd = 2.0 * zeta * omega_n_rad_s
        self.arm_traj = arm_traj
        self._arm_cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _arms(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # RK4 asks for t + dt/2 twice and t + dt again at the next step's start.
        hit = self._arm_cache.get(t)
        if hit is None:
            hit = self._arms_uncached(t)
            if len(self._arm_cache) > 8:
                self._arm_cache.clear()
            self._arm_cache[t] = hit
        return hit

    def _arms_uncached(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """c, h and dh/dt at time t (dh/dt by central difference of the smooth trajectory)."""
        if self.arm_traj is None:
            return np.zeros(3), np.zeros(3), np.zeros(3)
        c, h = arm_com_and_momentum(self.v, *self.arm_traj(t))
        d = 1e-5
        _, hp = arm_com_and_momentum(self.v, *self.arm_traj(t + d))
        _, hm = arm_com_and_momentum(self.v, *self.arm_traj(t - d))
        return c, h, (hp - hm) / (2 * d)

    def _deriv(self, t: float, x: np.ndarray, f_cmd: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        roll, pitch = x[0], x[1]
        w = x[3:6]
        f = x[6:]
        W = self.N @ f
        c, h, hdot = self._arms(t)
        tau = W[3:] - np.cross(c, W[:3]) + tau_ext
        wdot = self.I_inv @ (tau - np.cross(w, self.I @ w + h) - hdot)
        sr, cr, tp, cp = math.sin(roll), math.cos(roll), math.tan(pitch), math.cos(pitch)
        att_dot = np.array(
            [w[0] + sr * tp * w[1] + cr * tp * w[2], cr * w[1] - sr * w[2], (sr * w[1] + cr * w[2]) / cp]
        )
        return np.concatenate([att_dot, wdot, (f_cmd - f) / self.T])

    def run(
        self,
        duration_s: float,
        roll_sp: Callable[[float], float] = lambda t: 0.0,
        tau_ext: Callable[[float], Vec3] = lambda t: (0.0, 0.0, 0.0),
        obs_rate_hz: float = 250.0,
        gyro_noise_rad_s: float = 0.0,
        seed: int = 0,
    ) -> Samples:
        dt = 1e-3
        steps = round(duration_s / dt)
        every = round(1.0 / (obs_rate_hz * dt))
        rng = np.random.default_rng(seed)
        mg = self.v.total_mass_kg * G_M_S2
        f_hover = self.mixer @ np.array([mg, 0.0, 0.0, 0.0])
        x = np.concatenate([np.zeros(6), f_hover])
        u_applied = np.asarray(rotors.command_from_thrust(f_hover, self.v.thrust))
        out_t, out_w, out_u, out_tau, out_roll, out_arms = [], [], [], [], [], []
        for k in range(steps + 1):
            t = k * dt
            if k % every == 0:
                out_t.append(t)
                out_w.append(
                    x[3:6] + rng.normal(0.0, gyro_noise_rad_s, 3) if gyro_noise_rad_s else x[3:6].copy()
                )
                out_u.append(u_applied.copy())
                out_tau.append(tau_ext(t))
                out_roll.append(x[0])
                out_arms.append(self.arm_traj(t) if self.arm_traj else ((0.0,) * 3,) * 4)
            if k == steps:
                break
            # PD attitude loop with gyroscopic feed-forward, as a PX4-like rate loop would close it.
            w = x[3:6]
            err = np.array([roll_sp(t) - x[0], -x[1], -x[2]])
            m_cmd = self.I @ (self.kp * err - self.kd * w) + np.cross(w, self.I @ w)
            thrust_up = mg / (math.cos(x[0]) * math.cos(x[1]))
            f_des = self.mixer @ np.concatenate([[thrust_up], m_cmd])
            u_applied = np.asarray(rotors.command_from_thrust(f_des, self.v.thrust))
            f_cmd = np.asarray(rotors.thrust_from_command(u_applied, self.v.thrust))
            te = np.asarray(tau_ext(t), dtype=float)  # held over the step: steps switch on the ms grid
            k1 = self._deriv(t, x, f_cmd, te)
            k2 = self._deriv(t + dt / 2, x + dt / 2 * k1, f_cmd, te)
            k3 = self._deriv(t + dt / 2, x + dt / 2 * k2, f_cmd, te)
            k4 = self._deriv(t + dt, x + dt * k3, f_cmd, te)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        arms = tuple(np.array([a[i] for a in out_arms], dtype=float) for i in range(4))
        return Samples(
            np.array(out_t),
            np.array(out_w),
            np.array(out_u),
            np.array(out_tau),
            np.array(out_roll),
            arms,  # type: ignore[arg-type]
        )


def run_observer(obs: object, s: Samples, with_arms: bool = False) -> np.ndarray:
    """Feed the recorded samples to a scalar MomentumObserver; returns tau_hat (n, 3)."""
    out = np.zeros((len(s.t_s), 3))
    for i, t in enumerate(s.t_s):
        obs.set_motors(float(t), tuple(float(v) for v in s.u[i]))  # type: ignore[attr-defined]
        if with_arms:
            a = [tuple(float(v) for v in arr[i]) for arr in s.arms]
            obs.set_arms(float(t), *a)  # type: ignore[attr-defined]
        out[i] = obs.update(float(t), *(float(v) for v in s.omega_rad_s[i]))  # type: ignore[attr-defined]
    return out
