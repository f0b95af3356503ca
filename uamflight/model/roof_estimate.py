"""The roof plane the mission lands on: outlying contacts left out, the plane fitted, its 95 % interval.

One function for the flight (the probing refinement and the plan phase) and the exact replay, so both
see the same plane from the same contacts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uamflight.errors import DegenerateGeometryError
from uamflight.model.deflection import deflection_shift_world
from uamflight.model.frames import FloatArray, matrix_to_euler, quat_to_matrix
from uamflight.model.plane_uncertainty import (
    ContactGeometry,
    Sources,
    contact_geometry,
    normal_sigmas_m,
    plane_interval,
)
from uamflight.model.registration import estimate_plane
from uamflight.model.robust_plane import Outlier, reject_outliers
from uamflight.model.surface import Plane, fit_plane

if TYPE_CHECKING:
    from uamflight.config.mission import SurfaceConfig
    from uamflight.config.vehicle import VehicleConfig

Vec3f = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class PlaneContact:
    """What the plane needs of one contact; q_rad / q_wxyz None where unknown (no interval, no test)."""

    arm: str
    point_world_m: Vec3f
    p_body_m: Vec3f
    q_rad: Vec3f | None = None
    q_wxyz: Quat | None = None
    tau_nm: Vec3f | None = None  # the torque residual at the contact (deflection compensation)


@dataclass(frozen=True)
class RoofEstimate:
    plane: Plane  # its `outliers` index the contacts given
    outliers: tuple[Outlier, ...] = ()


def _geometry(contacts: Sequence[PlaneContact], vehicle: VehicleConfig) -> list[ContactGeometry] | None:
    out = []
    for c in contacts:
        if c.q_rad is None or c.q_wxyz is None:
            return None
        arm = vehicle.arms[c.arm]  # type: ignore[index]
        out.append(contact_geometry(c.arm, c.point_world_m, c.p_body_m, c.q_rad, c.q_wxyz, arm))
    return out


def _compensated(
    contacts: Sequence[PlaneContact], vehicle: VehicleConfig, surface: SurfaceConfig, normal_up: Vec3f
) -> list[PlaneContact]:
    """The contacts with their points moved by the unseen deflection under the contact force."""
    n = np.asarray(normal_up, dtype=float)
    out = []
    for c in contacts:
        C = surface.unseen_compliance_rad_per_nm.get(c.arm, (0.0, 0.0, 0.0))  # type: ignore[call-overload]
        if c.q_rad is None or c.q_wxyz is None or c.tau_nm is None or not any(C):
            out.append(c)
            continue
        shift = deflection_shift_world(
            c.q_rad,
            vehicle.arms[c.arm],  # type: ignore[index]
            C,
            c.tau_nm,
            c.p_body_m,
            vehicle.com_offset_body_m,
            quat_to_matrix(c.q_wxyz),
            n,
        )
        p = np.asarray(c.point_world_m, dtype=float) + shift
        out.append(dataclasses.replace(c, point_world_m=(float(p[0]), float(p[1]), float(p[2]))))
    return out


def estimate_roof(
    contacts: Sequence[PlaneContact],
    vehicle: VehicleConfig,
    surface: SurfaceConfig,
    R_plan: FloatArray,
    plan_pos_ned_m: Vec3f,
) -> RoofEstimate:
    """The plane under `contacts` (attitude `R_plan` and position at planning time), with its interval.

    With `surface.unseen_compliance_rad_per_nm` set, the points are first corrected for the deflection
    under the contact force along the normal of the uncorrected plane (model.deflection), then fitted
    again. Raises DegenerateGeometryError when the kept points do not define a plane. The interval stays
    None where a contact lacks its joints or attitude, or the perturbed points stop defining a plane.
    """
    first = _estimate(contacts, vehicle, surface, R_plan, plan_pos_ned_m)
    if not any(any(c) for c in surface.unseen_compliance_rad_per_nm.values()):
        return first
    corrected = _compensated(contacts, vehicle, surface, first.plane.normal)
    return _estimate(corrected, vehicle, surface, R_plan, plan_pos_ned_m)


def _estimate(
    contacts: Sequence[PlaneContact],
    vehicle: VehicleConfig,
    surface: SurfaceConfig,
    R_plan: FloatArray,
    plan_pos_ned_m: Vec3f,
) -> RoofEstimate:
    points = [c.point_world_m for c in contacts]
    geometry = _geometry(contacts, vehicle)
    src = Sources.from_config(surface.uncertainty)
    kept = list(range(len(contacts)))
    outliers: list[Outlier] = []
    if geometry is not None and len(contacts) >= 5 and surface.planner_frame == "world_points":
        sigmas = normal_sigmas_m(geometry, fit_plane(points).normal, src)
        kept, outliers = reject_outliers(points, sigmas, surface.outlier_sigma)
    axis = (float(R_plan[0, 0]), float(R_plan[1, 0]), float(R_plan[2, 0]))
    plane = estimate_plane(
        [points[i] for i in kept],
        [vehicle.arms[contacts[i].arm].end_effector_radius_m for i in kept],  # type: ignore[index]
        axis,
        frame=surface.planner_frame,
        body_points_m=[contacts[i].p_body_m for i in kept],
        plan_pos_ned_m=plan_pos_ned_m,
        plan_yaw_rad=matrix_to_euler(R_plan)[2],
    )
    plane = dataclasses.replace(plane, outliers=tuple(o.index for o in outliers))
    if geometry is not None:
        try:
            ci = plane_interval([geometry[i] for i in kept], axis, R_plan, src)
        except DegenerateGeometryError:
            pass
        else:
            plane = dataclasses.replace(
                plane, incline_ci95_deg=ci.incline_ci95_deg, heading_ci95_deg=ci.heading_ci95_deg
            )
    return RoofEstimate(plane, tuple(outliers))
