"""The contacted arm out of the way: after a contact it swings to its raised pose while the other probes.

The seed vehicle climbed `after_contact.climb_m` (0.4 m) first, every time, and came back down after the
swing: two position steps of 3-5 s each, three or four times a mission. With `short_lift` the arm
first backs off along its stroke (where it came from: free air) and the vehicle climbs only as far as
the swing needs to stay clear of any roof through the contact point up to `swing_max_incline_deg`
(`model.swing`): often not at all, else a few centimetres.
"""

from __future__ import annotations

import math

from uamflight.config import ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.result import ContactRecord
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.model.swing import climb_to_clear_m
from uamflight.ports import Vec3
from uamflight.reasons import Reason

# Raised in place: the body's answer to the swing (and to the press let go) dies out before the next
# stroke's detector listens; a climb and the way back gave it their settling time.
SWING_SETTLE_S = 0.5
_MIN_RETREAT_M = 0.01  # a shorter way back along the stroke is none: climb as the seed did


def raised_pose(arms: ArmMotion, cfg: MissionConfig, side: ArmSide) -> Vec3:
    """Arm up and to its side; the probing pose instead when the other arm is up (both up would put the
    pivots closer than the ring gear allows; the probing pose still clears this arm's own contact)."""
    other: ArmSide = "left" if side == "right" else "right"
    if abs(arms.q_target(other)[0] - cfg.after_contact.raised_q_rad[other][0]) < 0.05:
        return cfg.probing.pose_q_rad[side]
    return cfg.after_contact.raised_q_rad[side]


def _contact_body(rec: ContactRecord, base: Vec3, yaw: float) -> Vec3:
    """The contact point in the body frame of a level vehicle hovering at `base` with heading `yaw`."""
    dn, de, dd = (rec.point_world_m[i] - base[i] for i in range(3))
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * dn + s * de, -s * dn + c * de, dd)


class Lift:
    """Gets a contacted arm out of the way (`clear`): the vehicle, the arms, their configs."""

    def __init__(self, io: VehicleIO, arms: ArmMotion, vehicle: VehicleConfig, cfg: MissionConfig) -> None:
        self._io, self._arms, self._vehicle, self._cfg = io, arms, vehicle, cfg

    async def clear(self, rec: ContactRecord, base: Vec3, yaw: float) -> float:
        """Raise the contacted arm clear of the roof and be back at `base`; the raised clearance [m]."""
        io, arms, cfg = self._io, self._arms, self._cfg
        t = cfg.timeouts
        ac = cfg.after_contact
        tol = t.setpoint_tolerance_m
        # Straight up from the contact runs into the workspace's inner hole; the raised pose (arm up and
        # to its side) is always reachable and clears the roof even on the uphill side of a steep roof.
        q_up = raised_pose(arms, cfg, rec.arm)
        if ac.short_lift:
            climb = await self._back_off(rec, base, yaw, q_up)
            top = (base[0], base[1], base[2] - climb)
        else:
            climb = ac.climb_m
            here = io.flight.state().pos_ned_m
            top = (here[0], here[1], here[2] - climb)
        if climb > 0.0:
            await io.goto(top, yaw, tol, t.probe_s)
        await arms.move_joints({rec.arm: q_up}, t.set_arms_s)
        raised_z = arms.ee_body(rec.arm)[2]
        clearance = rec.p_e_body_m[2] - raised_z
        if clearance < ac.raise_arm_m - 1e-3:
            raise MissionAborted(Reason.RAISE_ARM_FAILED, f"{rec.arm} arm raised only {clearance:.2f} m")
        if climb > 0.0:
            await io.goto(base, yaw, tol, t.probe_s)
        else:
            await io.wait(SWING_SETTLE_S)
        return clearance

    async def _back_off(self, rec: ContactRecord, base: Vec3, yaw: float, q_up: Vec3) -> float:
        """Back the arm off along its stroke; the climb [m] its swing to `q_up` then needs (<= climb_m)."""
        arms, cfg = self._arms, self._cfg
        ac = cfg.after_contact
        side = rec.arm
        d = arms.probe_direction(side)
        ee = arms.ee_body(side)
        start = cfg.probing.start_body_m[side]
        travelled = sum((ee[i] - start[i]) * d[i] for i in range(3))
        back = min(ac.retreat_m, travelled)
        if back < _MIN_RETREAT_M:
            q_back: Vec3 | None = arms.q_target(side)  # at its stroke's start already (parked there)
        else:
            q_back = arms.ik(side, (ee[0] - back * d[0], ee[1] - back * d[1], ee[2] - back * d[2]))
        if q_back is None:
            return ac.climb_m
        arm = self._vehicle.arms[side]
        margin = ac.swing_margin_m + arm.end_effector_radius_m
        need = climb_to_clear_m(
            q_back, q_up, arm, _contact_body(rec, base, yaw), ac.swing_max_incline_deg, margin
        )
        await arms.move_joints({side: q_back}, cfg.timeouts.set_arms_s)
        # Never more than the seed's climb: past it the check is only stricter than what flew (and a
        # centimetre of rounding is not worth a position step).
        return 0.0 if need < 0.01 else min(ac.climb_m, need)
