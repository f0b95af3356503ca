"""Rotor geometry -> allocation matrix N (rotor thrusts -> body force and moments, FRD at the CoM).

Each rotor i has a hub position p_i, a unit thrust axis a_i and a spin sign s_i (+1 ccw seen from
above, -1 cw). Its thrust f_i gives force f_i a_i and moment f_i (p_i x a_i - s_i k_m a_i): the lever
arm plus the rotor drag torque (PX4's ActuatorEffectivenessRotors model, KM > 0 for ccw). A tangential
tilt t turns a_i toward the direction that adds to the drag torque, which is where this vehicle's yaw
authority comes from (5 deg: sin 5 deg x 0.295 m of lever per newton, against 0.012 m of drag).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from uamflight.model.frames import FloatArray

if TYPE_CHECKING:
    from uamflight.config.vehicle import ThrustModel, VehicleConfig


def rotor_axes(vehicle: VehicleConfig) -> FloatArray:
    """Unit thrust axes (n, 3) in the body frame (up is -z in FRD)."""
    axes = []
    for r in vehicle.rotors:
        px, py, _ = r.position_body_m
        s = 1.0 if r.spin == "ccw" else -1.0
        t = math.radians(r.tilt_deg)
        lever = math.hypot(px, py)
        tx, ty = (-py / lever, px / lever) if lever > 0.0 else (0.0, 0.0)
        axes.append((s * math.sin(t) * tx, s * math.sin(t) * ty, -math.cos(t)))
    return np.array(axes)


def allocation_matrix(vehicle: VehicleConfig, com_body_m: FloatArray | None = None) -> FloatArray:
    """N (6, n): [force; moment] about the CoM in the body frame per newton of each rotor's thrust.

    `com_body_m` moves the moment reference point (the CoM shift when the arms move).
    """
    axes = rotor_axes(vehicle)
    com = np.zeros(3) if com_body_m is None else np.asarray(com_body_m, dtype=float)
    km = vehicle.thrust.drag_torque_per_thrust_m
    cols = []
    for r, a in zip(vehicle.rotors, axes, strict=True):
        s = 1.0 if r.spin == "ccw" else -1.0
        p = np.asarray(r.position_body_m, dtype=float) - com
        cols.append(np.concatenate([a, np.cross(p, a) - s * km * a]))
    return np.array(cols).T


def moment_matrix(vehicle: VehicleConfig) -> FloatArray:
    """N_O (3, n): the moment rows of N, what the observer needs."""
    return allocation_matrix(vehicle)[3:, :]


def thrust_from_command(u: FloatArray | float, model: ThrustModel) -> FloatArray:
    """Rotor thrust [N] from normalized motor commands in [0, 1] (clipped there: saturation)."""
    uc = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    if model.kind == "linear":
        return np.asarray(model.thrust_per_command_n * uc)
    w = uc * model.max_rotor_speed_rad_s
    return np.asarray(model.kf_n_s2_rad2 * w * w)


def command_from_thrust(f: FloatArray | float, model: ThrustModel) -> FloatArray:
    """Inverse of `thrust_from_command`, clipped to [0, 1]."""
    fc = np.maximum(np.asarray(f, dtype=float), 0.0)
    if model.kind == "linear":
        u = fc / model.thrust_per_command_n
    else:
        u = np.sqrt(fc / model.kf_n_s2_rad2) / model.max_rotor_speed_rad_s
    return np.asarray(np.clip(u, 0.0, 1.0))


def max_thrust_n(model: ThrustModel) -> float:
    return float(thrust_from_command(1.0, model))


def moments_from_commands(u: FloatArray, vehicle: VehicleConfig) -> FloatArray:
    """Body moments [N m] produced by normalized motor commands (the observer's tau_u)."""
    return np.asarray(moment_matrix(vehicle) @ thrust_from_command(u, vehicle.thrust))


def controllable_rows(vehicle: VehicleConfig) -> FloatArray:
    """(4, n): collective thrust along -z (up) and the three moments, the autopilot's outputs."""
    N = allocation_matrix(vehicle)
    return np.vstack([-N[2:3, :], N[3:, :]])


def mixer(vehicle: VehicleConfig) -> FloatArray:
    """(n, 4) pseudo-inverse of `controllable_rows`: [thrust_up_n, Mx, My, Mz] -> rotor thrusts [N]."""
    return np.asarray(np.linalg.pinv(controllable_rows(vehicle)))
