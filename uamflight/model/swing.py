"""How far the vehicle must climb before an arm swings from a contact to its raised pose.

After a contact the contacted arm is swung out of the way (`after_contact.raised_q_rad`). The seed
vehicle climbed 0.4 m first, whatever the roof, and came back down afterwards: two position steps of
3-5 s each, after every contact. The roof is not known yet (one or two points of it), but a roof is
no steeper than some bound, so it lies below the cone through the contact point whose surface rises
at that incline in every direction: a plane through the point at incline <= the bound is under it.
The region above that cone is convex, so a straight link whose two ends clear it clears it all; the
swing is checked at its joints (pivot, q2 joint, elbow, end-effector) along the path the servos take:
every joint at the same speed toward its goal, each stopping when it gets there
(`after_contact` in the mission config; `mission/probing.py` uses it).

Body frame (x forward, y right, z down), the vehicle at the place it will hover, level.
Plain floats: called a few times a mission, no hot path.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

from uamflight.model.arm import chain_point_and_velocity

if TYPE_CHECKING:
    from uamflight.config.vehicle import ArmConfig

Vec3 = tuple[float, float, float]
#: joint-space step between two checked poses [rad]: at most ~0.8 m of reach, 1.6 cm of arc
SWING_STEP_RAD = 0.02


def swing_poses(q_from: Vec3, q_to: Vec3, step_rad: float = SWING_STEP_RAD) -> Iterator[Vec3]:
    """The joints along a move where every joint runs at the same speed and stops at its goal."""
    deltas = [b - a for a, b in zip(q_from, q_to, strict=True)]
    longest = max(abs(d) for d in deltas)
    n = max(1, math.ceil(longest / step_rad))
    for k in range(n + 1):
        s = longest * k / n
        yield (
            q_from[0] + math.copysign(min(abs(deltas[0]), s), deltas[0]),
            q_from[1] + math.copysign(min(abs(deltas[1]), s), deltas[1]),
            q_from[2] + math.copysign(min(abs(deltas[2]), s), deltas[2]),
        )


def chain_points(q: Vec3, arm: ArmConfig) -> list[Vec3]:
    """The pivot, the q2 joint, the elbow and the end-effector in the body frame [m]."""
    L1, L2, L3 = arm.link_lengths_m
    px, py, pz = arm.pivot_body_m
    out: list[Vec3] = [(px, py, pz)]
    for lengths in ((L1, 0.0, 0.0), (L1, L2, 0.0), (L1, L2, L3)):
        (x, y, z), _ = chain_point_and_velocity(q, (0.0, 0.0, 0.0), *lengths)
        out.append((px + x, py + y, pz + z))
    return out


def climb_to_clear_m(
    q_from: Vec3,
    q_to: Vec3,
    arm: ArmConfig,
    contact_body_m: Vec3,
    max_incline_deg: float,
    margin_m: float,
) -> float:
    """The climb [m, >= 0] that keeps the whole arm `margin_m` above every roof through `contact_body_m`
    no steeper than `max_incline_deg`, all along the swing from `q_from` to `q_to`."""
    slope = math.tan(math.radians(max_incline_deg))
    cx, cy, cz = contact_body_m
    need = 0.0
    for q in swing_poses(q_from, q_to):
        for x, y, z in chain_points(q, arm):
            above_m = cz - z  # z is down
            need = max(need, math.hypot(x - cx, y - cy) * slope + margin_m - above_m)
    return need
