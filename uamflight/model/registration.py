"""Which detected contacts count, and the roof plane from the ones that do.

The rules the flight applies to a detector event (and that the replays apply to a logged one): it needs
the joint state of its gyro sample, it must localize to an arm (the virtual-moment test), to an arm that
was probing, and its world point must be at least `localization.min_point_separation_m` from every
contact taken before. The plane: three or more points by SVD, two points with the horizontal body x axis
(the paper's heading-aligned case), then shifted one end-effector radius down to the roof surface; or,
as a baseline, the seed's planner (body points turned by the yaw only).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from uamflight.errors import DegenerateGeometryError
from uamflight.model.contact import ContactEvent, contact_point_world, localize
from uamflight.model.frames import FloatArray, quat_to_matrix
from uamflight.model.load import LoadEvent
from uamflight.model.pipeline import probe_direction
from uamflight.model.surface import Plane, fit_plane, plane_from_two_points_and_axis

if TYPE_CHECKING:
    from uamflight.config.mission import MissionConfig
    from uamflight.config.vehicle import ArmSide, VehicleConfig

Vec3f = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Joints = Mapping["ArmSide", tuple[Vec3f, Vec3f]]  # per arm: (q [rad], qdot [rad/s])
_SIDES: tuple[ArmSide, ArmSide] = ("right", "left")


@dataclass(frozen=True)
class Contact:
    """A contact that counts: which arm, when (`t_s` detected, `onset_t_s` first above threshold), where."""

    arm: ArmSide
    t_s: float
    onset_t_s: float
    point_world_m: Vec3f
    p_e_body_m: Vec3f
    tau_nm: Vec3f
    angle_deg: float  # localization angle; -1 for a blocked or load contact (not localized by torque)
    method: Literal["torque", "blocked", "load"] = "torque"
    # The contacting arm's joint angles and the attitude the point was placed with (the plane's interval
    # propagates their errors); None where the caller did not have them.
    q_rad: Vec3f | None = None
    q_wxyz: Quat | None = None
    force_n: float | None = None  # the load channel's push-back force at detection (load contacts) [N]


@dataclass(frozen=True)
class Rejection:
    t_s: float
    why: str  # no_joint_state | unlocalized | inactive_arm_<side> | too_close_to_previous
    tau_nm: Vec3f


def _too_close(point: Vec3f, previous: Sequence[Vec3f], cfg: MissionConfig) -> bool:
    sep = cfg.localization.min_point_separation_m
    return any(math.dist(p, point) < sep for p in previous)


def register_contact(
    event: ContactEvent,
    joints: Joints | None,
    pos_ned_m: Vec3f,
    q_wxyz: tuple[float, float, float, float],
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    active: Collection[ArmSide],
    previous_points: Sequence[Vec3f],
) -> Contact | Rejection:
    """The contact a detector event gives (joints and pose of its own gyro sample), or why it does not."""
    if joints is None:
        return Rejection(event.t_s, "no_joint_state", event.tau_nm)
    dirs = {s: probe_direction(cfg.probing, s) for s in _SIDES}
    loc = localize(event.tau_nm, joints, vehicle, dirs, cfg.localization)
    if loc.side is None or loc.p_e_body_m is None:
        return Rejection(event.t_s, "unlocalized", event.tau_nm)
    if loc.side not in active:
        return Rejection(event.t_s, f"inactive_arm_{loc.side}", event.tau_nm)
    p_w = contact_point_world(pos_ned_m, quat_to_matrix(q_wxyz), loc.p_e_body_m)
    point = (float(p_w[0]), float(p_w[1]), float(p_w[2]))
    if _too_close(point, previous_points, cfg):
        return Rejection(event.t_s, "too_close_to_previous", event.tau_nm)
    p_e = loc.p_e_body_m
    q = joints[loc.side][0]
    return Contact(
        arm=loc.side,
        t_s=event.t_s,
        onset_t_s=event.onset_t_s,
        point_world_m=point,
        p_e_body_m=(float(p_e[0]), float(p_e[1]), float(p_e[2])),
        tau_nm=event.tau_nm,
        angle_deg=float(loc.angle_deg[loc.side]),
        q_rad=(float(q[0]), float(q[1]), float(q[2])),
        q_wxyz=q_wxyz,
    )


def register_blocked(
    side: ArmSide,
    t_s: float,
    onset_t_s: float,
    p_ee_world_m: Vec3f,
    p_ee_body_m: Vec3f,
    tau_nm: Vec3f,
    cfg: MissionConfig,
    previous_points: Sequence[Vec3f],
    q_rad: Vec3f | None = None,
    q_wxyz: Quat | None = None,
) -> Contact | None:
    """A blocked end-effector (see `BlockedChannel`) as a contact; None when too close to an earlier one."""
    if _too_close(p_ee_world_m, previous_points, cfg):
        return None
    return Contact(side, t_s, onset_t_s, p_ee_world_m, p_ee_body_m, tau_nm, -1.0, "blocked", q_rad, q_wxyz)


def register_load(
    event: LoadEvent,
    pos_ned_m: Vec3f,
    q_wxyz: Quat,
    tau_nm: Vec3f,
    cfg: MissionConfig,
    active: Collection[ArmSide],
    previous_points: Sequence[Vec3f],
) -> Contact | Rejection:
    """A load-channel event as a contact: the arm is the one whose joints felt it, the point its
    end-effector at that joint sample, placed with `q_wxyz` (level removed) and `pos_ned_m`."""
    if event.side not in active:
        return Rejection(event.t_s, f"inactive_arm_{event.side}", tau_nm)
    p_w = contact_point_world(pos_ned_m, quat_to_matrix(q_wxyz), event.p_e_body_m)
    point = (float(p_w[0]), float(p_w[1]), float(p_w[2]))
    if _too_close(point, previous_points, cfg):
        return Rejection(event.t_s, "too_close_to_previous", tau_nm)
    return Contact(
        event.side, event.t_s, event.onset_t_s, point, event.p_e_body_m, tau_nm, -1.0, "load",
        q_rad=event.q_rad, q_wxyz=q_wxyz, force_n=event.force_n,
    )  # fmt: skip


PlannerFrame = Literal["world_points", "yaw_only_body_points"]


def yaw_only_points(body_points_m: Sequence[Vec3f], pos_ned_m: Vec3f, yaw_rad: float) -> list[Vec3f]:
    """The seed planner's world points: body-frame points turned by the heading only, plus one position.

    What the seed did with its contacts (notes/hardware-errors.md 0.2): each body point as measured at its
    own contact, all placed with the one pose of planning time; roll and pitch are not applied.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    px, py, pz = pos_ned_m
    return [(px + c * x - s * y, py + s * x + c * y, pz + z) for x, y, z in body_points_m]


def estimate_plane(
    points: Sequence[Vec3f],
    radii_m: Sequence[float],
    body_x_world: Vec3f | FloatArray,
    *,
    frame: PlannerFrame = "world_points",
    body_points_m: Sequence[Vec3f] = (),
    plan_pos_ned_m: Vec3f = (0.0, 0.0, 0.0),
    plan_yaw_rad: float = 0.0,
) -> Plane:
    """The roof plane under the contact points (end-effector sphere centres of radii `radii_m`).

    Two points: the roof contains the body x axis at probing time (heading-aligned), taken horizontal;
    its vertical part is the vehicle's pitch, not the roof's. The points are sphere centres, the roof is
    one (mean) radius further along -normal: the slope is unaffected, the height (touchdown) is not.
    `frame` "yaw_only_body_points" is the seed's planner instead (`surface.planner_frame`): the body
    points `body_points_m` placed by `yaw_only_points` with the planning pose, the two-point normal
    (p2 - p1) x x_body turned by the yaw (`body_x_world` is then unused); three or more by SVD.
    Raises DegenerateGeometryError (a ModelError) when the points do not define a plane.
    """
    if len(points) < 2 or len(radii_m) != len(points):
        raise DegenerateGeometryError(f"{len(points)} contact points (and {len(radii_m)} radii)")
    if frame == "yaw_only_body_points":
        if len(body_points_m) != len(points):
            raise DegenerateGeometryError(f"{len(body_points_m)} body points for {len(points)} contacts")
        points = yaw_only_points(body_points_m, plan_pos_ned_m, plan_yaw_rad)
        axis: Vec3f = (math.cos(plan_yaw_rad), math.sin(plan_yaw_rad), 0.0)
    else:
        axis = (float(body_x_world[0]), float(body_x_world[1]), 0.0)
    if len(points) >= 3:
        plane = fit_plane(list(points))
    else:
        plane = plane_from_two_points_and_axis(points[0], points[1], axis)
    r = sum(radii_m) / len(radii_m)
    n, c0 = plane.normal, plane.centroid_ned_m
    surface = (c0[0] - r * n[0], c0[1] - r * n[1], c0[2] - r * n[2])
    return dataclasses.replace(plane, centroid_ned_m=surface)
