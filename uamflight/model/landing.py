"""Landing plan on the estimated roof plane: approach point, heading, slope-matching arm poses.

The vehicle faces down the slope (or up, per config) and sets down level on its rear feet and both
end-effectors. With the feet `leg_to_pivot_m` behind the arm pivot and the end-effectors `reach` ahead of
it, the end-effectors sit (leg_to_pivot + reach) tan(incline) lower than the feet (the seed formula,
paper Fig. "slope"): z_e = leg_height + (leg_to_pivot + reach) tan(alpha) in body FRD.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uamflight.errors import LandingRefused, UnreachableError
from uamflight.model.arm import inverse_kinematics, pivots_separated
from uamflight.model.frames import rot_z, wrap_pi
from uamflight.reasons import Reason

if TYPE_CHECKING:
    from uamflight.config.mission import LandingConfig, SurfaceConfig
    from uamflight.config.vehicle import ArmSide, VehicleConfig
    from uamflight.model.surface import Plane

Vec3f = tuple[float, float, float]


@dataclass(frozen=True)
class LandingPlan:
    approach_ned_m: Vec3f  # body origin, approach_height_m above the centroid
    touchdown_ned_m: Vec3f  # body origin when landed (level body, feet on the plane)
    yaw_rad: float
    ee_body_m: dict[ArmSide, Vec3f]
    q_rad: dict[ArmSide, Vec3f]
    incline_deg: float
    heading_deg: float  # where the nose points, from north [0, 360)
    ee_forward_used_m: float


def ee_height_m(vehicle: VehicleConfig, cfg: LandingConfig, incline_deg: float, forward_m: float) -> float:
    """Body z of the end-effectors [m] for an end-effector body x of `forward_m` (downhill: lower)."""
    reach = cfg.ee_forward_reach_m + (forward_m - cfg.ee_forward_m)
    sign = 1.0 if cfg.heading == "downhill" else -1.0
    gear = vehicle.landing_gear
    return gear.leg_height_m + sign * (gear.leg_to_pivot_m + reach) * math.tan(math.radians(incline_deg))


def _forward_candidates(cfg: LandingConfig) -> list[float]:
    out = [cfg.ee_forward_m]
    i = 1
    while True:
        x = round(cfg.ee_forward_m - i * cfg.ee_forward_step_m, 9)
        if x < cfg.ee_forward_min_m - 1e-12:
            return out
        out.append(x)
        i += 1


def plan_landing(
    plane: Plane, vehicle: VehicleConfig, cfg: LandingConfig, surface_cfg: SurfaceConfig, n_contacts: int
) -> LandingPlan:
    """Plan the landing or raise `LandingRefused(reason, message)`.

    Reasons: too_few_contacts, residual_too_high, incline_too_steep, unreachable. If the arms cannot reach
    the configured end-effector x, smaller x are tried down to `ee_forward_min_m` (on flat ground the seed's
    0.18 m needs q2 beyond its limit); `ee_forward_used_m` says which one the plan uses.
    """
    if n_contacts < cfg.min_contacts:
        raise LandingRefused(
            Reason.TOO_FEW_CONTACTS,
            f"{n_contacts} contact(s), at least {cfg.min_contacts} needed to trust the plane",
        )
    if not plane.residual_rms_m <= surface_cfg.max_residual_m:
        raise LandingRefused(
            Reason.RESIDUAL_TOO_HIGH,
            f"plane fit residual {plane.residual_rms_m * 1000:.1f} mm exceeds "
            f"{surface_cfg.max_residual_m * 1000:.1f} mm",
        )
    if not plane.incline_deg <= cfg.max_incline_deg + 1e-9:  # 1e-9: a fitted 35.0 may read 35.0000000001
        raise LandingRefused(
            Reason.INCLINE_TOO_STEEP,
            f"incline {plane.incline_deg:.1f} deg exceeds {cfg.max_incline_deg:.1f} deg",
        )
    heading = (
        plane.downhill_heading_deg
        if cfg.heading == "downhill"
        else (plane.downhill_heading_deg + 180.0) % 360.0
    )
    yaw = wrap_pi(math.radians(heading))
    tried: list[str] = []
    found: tuple[float, dict[ArmSide, Vec3f], dict[ArmSide, Vec3f]] | None = None
    for x in _forward_candidates(cfg):
        z = ee_height_m(vehicle, cfg, plane.incline_deg, x)
        targets: dict[ArmSide, Vec3f] = {"right": (x, cfg.ee_lateral_m, z), "left": (x, -cfg.ee_lateral_m, z)}
        q: dict[ArmSide, Vec3f] = {}
        try:
            for side, p in targets.items():
                arm = vehicle.arms[side]
                sol = inverse_kinematics(p, arm, q_near=arm.stowed_q_rad)
                q[side] = (float(sol[0]), float(sol[1]), float(sol[2]))
        except UnreachableError:
            tried.append(f"x {x:.2f} m: out of reach")
            continue
        if not pivots_separated(q["right"][0], q["left"][0], vehicle.pivot_separation_min_rad):
            tried.append(f"x {x:.2f} m: pivots closer than {vehicle.pivot_separation_min_rad:.2f} rad")
            continue
        found = (x, targets, q)
        break
    if found is None:
        raise LandingRefused(
            Reason.UNREACHABLE,
            f"no end-effector pose reaches a {plane.incline_deg:.1f} deg roof ({'; '.join(tried)})",
        )
    x_used, targets, q = found
    n = np.asarray(plane.normal, dtype=float)
    c = np.asarray(plane.centroid_ned_m, dtype=float)
    gear = vehicle.landing_gear
    feet_w = rot_z(yaw) @ np.mean(np.asarray(gear.feet_body_m, dtype=float), axis=0)
    # Body origin over the centroid, foot points on the plane (as the end-effector formula assumes; the
    # contact spheres' radii are left to the descent, which ends on touch, not on this height).
    z_b = float(c[2] - float(n @ feet_w) / n[2])
    touchdown = (float(c[0]), float(c[1]), z_b)
    approach = (float(c[0]), float(c[1]), float(c[2]) - cfg.approach_height_m)
    return LandingPlan(
        approach_ned_m=approach,
        touchdown_ned_m=touchdown,
        yaw_rad=yaw,
        ee_body_m=targets,
        q_rad=q,
        incline_deg=plane.incline_deg,
        heading_deg=heading,
        ee_forward_used_m=x_used,
    )
