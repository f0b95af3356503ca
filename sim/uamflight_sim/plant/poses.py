"""Resting poses for tests and benchmarks: the paper's landing pose on a roof, placed at rest.

Landing pose (seed landing planner, DESIGN.md section 3): level body, nose downhill, rear feet on the
roof, end-effectors at body (0.18, +-0.45, 0.11 + 0.37 tan(incline)). The configured foot points and
the end-effector FK point are the centres of the contact spheres, so the pose is placed with the
lowest sphere just touching the roof; the vehicle then settles under gravity.
"""

from __future__ import annotations

import math

import numpy as np

from uamflight.config.vehicle import ArmSide, VehicleConfig
from uamflight.model.arm import forward_kinematics, inverse_kinematics
from uamflight.model.frames import quat_to_matrix
from uamflight_sim.scenario import RoofConfig

Vec3 = tuple[float, float, float]


def roof_frame_ned(roof: RoofConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (downhill along the surface, across, upward normal) of the roof, NED."""
    th = math.radians(roof.incline_deg)
    ps = math.radians(roof.heading_deg)
    # Downhill along the surface: horizontal heading direction tilted down (+z) by the incline.
    a = np.array([math.cos(th) * math.cos(ps), math.cos(th) * math.sin(ps), math.sin(th)])
    n = np.array([math.sin(th) * math.cos(ps), math.sin(th) * math.sin(ps), -math.cos(th)])
    b = np.cross(n, a)
    return a, b, n


def landing_joints(
    vehicle: VehicleConfig, incline_deg: float, ee_x_m: float = 0.18, ee_y_m: float = 0.45
) -> dict[str, Vec3]:
    lg = vehicle.landing_gear
    reach = lg.leg_to_pivot_m + ee_x_m
    z = lg.leg_height_m + reach * math.tan(math.radians(incline_deg))
    out: dict[str, Vec3] = {}
    sides: tuple[tuple[ArmSide, float], ...] = (("right", 1.0), ("left", -1.0))
    for side, sign in sides:
        arm = vehicle.arms[side]
        q = inverse_kinematics((ee_x_m, sign * ee_y_m, z), arm, q_near=arm.stowed_q_rad)
        out[side] = (float(q[0]), float(q[1]), float(q[2]))
    return out


def rest_on_roof(
    vehicle: VehicleConfig, roof: RoofConfig, joints: dict[str, Vec3], clearance_m: float = 0.001
) -> tuple[Vec3, tuple[float, float, float, float]]:
    """Body origin (NED) and attitude of the level vehicle, nose downhill, resting over the roof centre."""
    yaw = math.radians(roof.heading_deg)
    q = (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))
    R = quat_to_matrix(q)
    _, _, n = roof_frame_ned(roof)
    spheres = [
        (np.asarray(f, dtype=float), vehicle.landing_gear.foot_radius_m)
        for f in vehicle.landing_gear.feet_body_m
    ]
    for side, qj in joints.items():
        arm = vehicle.arms[side]  # type: ignore[index]
        spheres.append((forward_kinematics(qj, arm), arm.end_effector_radius_m))
    centroid_b = np.mean([c for c, _ in spheres], axis=0)
    p0 = np.asarray(roof.center_ned_m, dtype=float)
    # Put the contact centroid over the roof centre, then move along the normal until the lowest
    # sphere is `clearance_m` above the surface.
    origin = p0 - R @ centroid_b
    heights = [float(n @ (origin + R @ c - p0)) - r for c, r in spheres]
    origin = origin + n * (clearance_m - min(heights))
    return (float(origin[0]), float(origin[1]), float(origin[2])), q
