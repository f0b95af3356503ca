"""Refining the plane: more contacts, spread along the body x axis, while its incline interval is too wide.

Once the probing phase has its contacts (`Prober.run`), the plane they give is known well enough to aim
with. While its 95 % half-width is wider than `probing.refine_to_ci95_deg` (or the landing's limit,
`landing.max_incline_ci95_deg`) and the budget (`probing.max_contacts`) allows, the next spot is probed:
an arm and a step along the body x axis (steps 0, +-1, +-2 of `mode_3d.shift_m`, each arm; the spots
already touched are skipped), the one whose predicted contact narrows the incline most first
(`probing.refine_spots: designed`, model.spot_design) or in the order 0, +1, -1, +2, -2 (`ordered`).
The vehicle is placed so that the arm's stroke, started from its last contact's body point backed off
by a margin, is predicted to touch there: no search from above, a short stroke. The margin grows with
the height uncertainty of the prediction at that spot.

Moving between spots keeps the end-effectors off the roof: the pressing arm backs off along its stroke
first, the vehicle climbs to above both ends of its path (the plane is linear, so the clearance along
the straight path is at least that of its ends), an arm whose predicted clearance at the new spot is
short is raised, and only then the vehicle moves across and down.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable

import numpy as np

from uamflight.config import ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import DegenerateGeometryError, MissionAborted
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.phases import estimate_plane
from uamflight.mission.pipeline import Pipeline
from uamflight.mission.record import MissionRecord
from uamflight.mission.result import ContactRecord
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.model.frames import FloatArray, quat_to_matrix
from uamflight.model.spot_design import rank_spots
from uamflight.model.surface import Plane
from uamflight.ports import Vec3

SPOT_STEPS = (0, 1, -1, 2, -2)
# The probing phase's stroke (`Prober.stroke`): the arms advancing, at most this far [m] (None: to the
# workspace end), to a confirmed contact or None. Passed in, so refining needs no import of the prober.
Stroke = Callable[[list[ArmSide], float | None], Awaitable[ContactRecord | None]]

_TRANSIT_CLEARANCE_M = 0.03  # the vehicle's transit height above what both ends of its path need
_MIN_ARM_CLEARANCE_M = 0.08  # an idle end-effector predicted closer to the roof than this is raised
_MAX_MARGIN_M = 0.2  # the stroke's back-off, at most (the arm's workspace)
# Rotor hubs and feet at least this far above the predicted roof (a 9-inch disc's rim comes 0.115 sin(35 deg)
# = 0.07 m closer on a 35 deg roof): a spot that needs the vehicle lower is not probed from that arm.
_HULL_CLEARANCE_M = 0.2
# A refining stroke goes this far beyond the predicted touch, for a roof lower than predicted, and no
# further: deeper, an arm reaching down a sheet's valley laid its links on the roof and stalled (SITL).
_TRAVEL_AFTER_M = 0.08
# Positioning for a refining stroke stops at this share of probing.max_press_torque_nm (nothing should
# touch yet), climbs this far and skips the spot.
_POSITIONING_PRESS_SHARE = 0.5
_ESCAPE_CLIMB_M = 0.15


def _other(side: ArmSide) -> ArmSide:
    return "left" if side == "right" else "right"


class Refiner:
    def __init__(
        self,
        io: VehicleIO,
        arms: ArmMotion,
        stroke: Stroke,
        pipeline: Pipeline,
        record: MissionRecord,
        vehicle: VehicleConfig,
        cfg: MissionConfig,
        origin_ned_m: Vec3,
    ) -> None:
        self._io, self._arms, self._stroke, self._record = io, arms, stroke, record
        self._pipeline = pipeline
        self._vehicle, self._cfg = vehicle, cfg
        self._origin = origin_ned_m
        R = quat_to_matrix(io.flight.state().q_wxyz)
        fwd = np.array([R[0, 0], R[1, 0]])
        self._fwd = fwd / float(np.linalg.norm(fwd))
        # The end-effector sphere (the larger, if the arms differ: the prediction errs to the safe side).
        self._radius_m = max(a.end_effector_radius_m for a in vehicle.arms.values())
        self._pressing: ArmSide | None = None  # the arm left on the roof by the last refining stroke
        self.misses = 0  # refining strokes that ended without a contact
        self.skipped = 0  # spots not probed: the vehicle would have had to come too close to the roof

    def wanted(self, plane: Plane | None) -> bool:
        """More contacts are worth taking: the interval is too wide, and the roof not surely too steep."""
        target = self.target_ci95_deg()
        if target is None or plane is None:
            return False
        ci = plane.incline_ci95_deg
        if ci is not None and plane.incline_deg - ci > self._cfg.landing.max_incline_deg:
            return False  # refused whatever more contacts say
        return ci is None or ci > target

    def target_ci95_deg(self) -> float | None:
        p = self._cfg.probing
        return (
            p.refine_to_ci95_deg
            if p.refine_to_ci95_deg is not None
            else self._cfg.landing.max_incline_ci95_deg
        )

    def _step_of(self, c: ContactRecord) -> int:
        d = np.array([c.point_world_m[0] - self._origin[0], c.point_world_m[1] - self._origin[1]])
        return round(float(d @ self._fwd) / self._cfg.mode_3d.shift_m)

    def _spots(self) -> list[tuple[ArmSide, int]]:
        contacts = self._record.result.contacts
        first = contacts[0].arm
        done = {(c.arm, self._step_of(c)) for c in contacts}
        order = [(a, k) for k in SPOT_STEPS for a in (first, _other(first))]
        return [s for s in order if s not in done]

    def _ranked(self, spots: list[tuple[ArmSide, int]], plane: Plane) -> list[tuple[ArmSide, int]]:
        """The spots, the one whose predicted contact narrows the incline most first (model.spot_design);
        an arm without a contact yet (no touch to aim from) last."""
        R = quat_to_matrix(self._io.attitude(self._io.flight.state().q_wxyz))
        pts = [(c.point_world_m[0], c.point_world_m[1]) for c in self._record.result.contacts]
        nx, ny, nz = plane.normal
        gradient = (nx / -nz, ny / -nz)
        aimed, blind = [], []
        cand: list[tuple[float, float]] = []
        for side, step in spots:
            last = self._last_contact(side)
            if last is None:
                blind.append((side, step))
                continue
            w = R @ np.asarray(self._touch_point(side, last.p_e_body_m), dtype=float)
            shift = step * self._cfg.mode_3d.shift_m
            cand.append(
                (
                    self._origin[0] + shift * float(self._fwd[0]) + float(w[0]),
                    self._origin[1] + shift * float(self._fwd[1]) + float(w[1]),
                )
            )
            aimed.append((side, step))
        return [aimed[i] for i in rank_spots(pts, cand, gradient)] + blind

    def _plane(self) -> Plane | None:
        try:
            return estimate_plane(self._io, self._record, self._vehicle, self._cfg)
        except (MissionAborted, DegenerateGeometryError):
            return None

    async def run(self) -> None:
        """Probe spot after spot while the plane is unsure and the budget lasts."""
        if self.target_ci95_deg() is None or self._cfg.mode_3d.enabled == "off":
            return
        tried: set[tuple[ArmSide, int]] = set()
        while len(self._record.result.contacts) < self._cfg.probing.max_contacts:
            plane = self._plane()
            if not self.wanted(plane):
                break
            assert plane is not None
            spots = [s for s in self._spots() if s not in tried]
            if not spots:
                break
            if self._cfg.probing.refine_spots == "designed":
                spots = self._ranked(spots, plane)
            tried.add(spots[0])
            await self._probe(spots[0][0], spots[0][1], plane)
        await self._leave_roof()

    def _last_contact(self, side: ArmSide) -> ContactRecord | None:
        mine = [c for c in self._record.result.contacts if c.arm == side]
        return mine[-1] if mine else None

    def _vehicle_z_for(self, plane: Plane, R: FloatArray, xy: tuple[float, float], p_body: Vec3) -> float:
        """The vehicle height (NED z) at `xy` that puts body point `p_body` on the roof (sphere centre)."""
        n = np.asarray(plane.normal, dtype=float)
        c = np.asarray(plane.centroid_ned_m, dtype=float)
        r = self._radius_m
        w = R @ np.asarray(p_body, dtype=float)
        return float((r + n @ c - n[0] * (xy[0] + w[0]) - n[1] * (xy[1] + w[1]) - n[2] * w[2]) / n[2])

    def _clearance(self, plane: Plane, R: FloatArray, pos: Vec3, p_body: Vec3) -> float:
        n = np.asarray(plane.normal, dtype=float)
        x = np.asarray(pos, dtype=float) + R @ np.asarray(p_body, dtype=float)
        r = self._radius_m
        return float(n @ (x - np.asarray(plane.centroid_ned_m, dtype=float))) - r

    def _hull_clearance(self, plane: Plane, R: FloatArray, pos: Vec3) -> float:
        """The lowest rotor hub or landing foot above the predicted roof, along its normal [m]."""
        hull = [r.position_body_m for r in self._vehicle.rotors] + list(
            self._vehicle.landing_gear.feet_body_m
        )
        return min(self._clearance(plane, R, pos, p) for p in hull)

    def _margin(self, plane: Plane, xy: tuple[float, float]) -> float:
        """The stroke's back-off at `xy`: the configured margin plus the prediction's height uncertainty."""
        ci = plane.incline_ci95_deg if plane.incline_ci95_deg is not None else 10.0
        dist = math.dist(xy, plane.centroid_ned_m[:2])
        return min(_MAX_MARGIN_M, self._cfg.probing.refine_margin_m + dist * math.tan(math.radians(ci)))

    def _touch_point(self, side: ArmSide, p_last: Vec3) -> Vec3:
        """Where on its stroke line the arm is aimed to touch: where it touched last, or earlier when that
        leaves less than _TRAVEL_AFTER_M of stroke before the reach limit."""
        d = np.asarray(self._arms.probe_direction(side), dtype=float)
        S = np.asarray(self._cfg.probing.start_body_m[side], dtype=float)
        rel = S - np.asarray(self._arms.pivot_body_m(side), dtype=float)
        rho = self._arms.ee_reach_limit_m(side)
        b = float(rel @ d)
        disc = b * b - (float(rel @ rel) - rho * rho)
        along = float((np.asarray(p_last, dtype=float) - S) @ d)
        if disc > 0.0:
            along = min(along, -b + math.sqrt(disc) - _TRAVEL_AFTER_M)
        p = S + along * d
        return (float(p[0]), float(p[1]), float(p[2]))

    async def _back_off(self, side: ArmSide, by_m: float) -> None:
        """The pressing arm back along its stroke, off the roof."""
        d = self._arms.probe_direction(side)
        p = self._arms.ee_body(side)
        await self._move_ee(side, (p[0] - by_m * d[0], p[1] - by_m * d[1], p[2] - by_m * d[2]))

    async def _move_ee(self, side: ArmSide, p_body_m: Vec3) -> bool:
        q = self._arms.ik(side, p_body_m)
        if q is None:
            return False
        await self._arms.move_joints({side: q}, self._cfg.timeouts.set_arms_s)
        return True

    async def _probe(self, side: ArmSide, step: int, plane: Plane) -> None:
        """One refining contact at (arm, step): place, stroke, back off."""
        t = self._cfg.timeouts
        tol = t.setpoint_tolerance_m
        yaw = math.radians(self._cfg.approach.yaw_deg)
        last = self._last_contact(side)
        if last is None:
            return
        d = self._arms.probe_direction(side)
        shift = step * self._cfg.mode_3d.shift_m
        xy = (self._origin[0] + shift * float(self._fwd[0]), self._origin[1] + shift * float(self._fwd[1]))
        margin = self._margin(plane, xy)
        p_t = self._touch_point(side, last.p_e_body_m)
        p_s: Vec3 = (p_t[0] - margin * d[0], p_t[1] - margin * d[1], p_t[2] - margin * d[2])
        q_s = self._arms.ik(side, p_s)
        if q_s is None:
            return
        if self._pressing is not None:
            await self._back_off(self._pressing, self._cfg.probing.refine_margin_m)
            self._pressing = None
        st = self._io.flight.state()
        R = quat_to_matrix(self._io.attitude(st.q_wxyz))
        here = st.pos_ned_m
        z_target = self._vehicle_z_for(plane, R, xy, p_t)
        if self._hull_clearance(plane, R, (xy[0], xy[1], z_target)) < _HULL_CLEARANCE_M:
            self.skipped += 1  # the body would come too close to the roof: not from this arm
            return
        z_here = self._vehicle_z_for(plane, R, (here[0], here[1]), p_t)
        z_transit = min(here[2], z_target, z_here) - _TRANSIT_CLEARANCE_M
        target: Vec3 = (xy[0], xy[1], z_target)
        other = _other(side)
        q_other = self._clear_pose(other, plane, R, target)
        raised = self._cfg.after_contact.raised_q_rad
        if q_other == raised[other] or self._is_raised(side):
            # A swing to or from the raised pose sweeps the end-effector out past body level: room first,
            # as after a first contact (after_contact.climb_m).
            z_transit = min(z_transit, here[2] - self._cfg.after_contact.climb_m)
        await self._io.goto((here[0], here[1], z_transit), yaw, tol, t.probe_s)
        await self._arms.move_joints({side: q_s}, t.set_arms_s)
        if q_other is not None:
            await self._arms.move_joints({other: q_other}, t.set_arms_s)
        for goal in ((xy[0], xy[1], z_transit), target):
            if not await self._goto_guarded(goal, yaw, tol, t.probe_s):
                # Something presses on an arm before its stroke: the roof is higher than predicted here.
                self.skipped += 1
                here = self._io.flight.state().pos_ned_m
                await self._io.goto((here[0], here[1], here[2] - _ESCAPE_CLIMB_M), yaw, tol, t.probe_s)
                await self._move_ee(side, self._cfg.probing.start_body_m[side])
                return
        rec = await self._stroke([side], margin + _TRAVEL_AFTER_M)
        if rec is None:
            self.misses += 1
            await self._move_ee(side, p_s)
            return
        self._record.add_contact(rec)
        self._pressing = side

    async def _goto_guarded(self, goal: Vec3, yaw: float, tol_m: float, timeout_s: float) -> bool:
        """Fly to `goal`; False (holding where it is) as soon as the torque residual shows a press.

        Off a stroke nothing should touch the roof; a predicted roof lower than the real one would have an
        arm resting on it while the vehicle hovers, and its roll oscillation grow (a SITL run flipped).
        """
        limit2 = (_POSITIONING_PRESS_SHARE * self._cfg.probing.max_press_torque_nm) ** 2
        self._io.guidance.set_goal(goal, yaw)
        async with self._io.clock.timeout(timeout_s):
            while not self._io.guidance.at_goal(tol_m):
                tau = self._pipeline.tau_nm
                if limit2 > 0.0 and tau[0] ** 2 + tau[1] ** 2 + tau[2] ** 2 > limit2:
                    self._io.guidance.hold_here()
                    return False
                await self._io.tick()
        return True

    def _is_raised(self, side: ArmSide) -> bool:
        return abs(self._arms.q_target(side)[0] - self._cfg.after_contact.raised_q_rad[side][0]) < 0.05

    def _clear_pose(self, side: ArmSide, plane: Plane, R: FloatArray, target: Vec3) -> Vec3 | None:
        """Where the idle arm goes so that it stays off the roof at `target`: None (where it is), its stroke
        start point (back along its stroke line), or the raised pose."""
        if self._clearance(plane, R, target, self._arms.ee_body(side)) >= _MIN_ARM_CLEARANCE_M:
            return None
        start = self._cfg.probing.start_body_m[side]
        if self._clearance(plane, R, target, start) >= _MIN_ARM_CLEARANCE_M:
            q = self._arms.ik(side, start)
            if q is not None:
                return q
        return self._cfg.after_contact.raised_q_rad[side]

    async def _leave_roof(self) -> None:
        if self._pressing is not None:
            await self._back_off(self._pressing, self._cfg.probing.refine_margin_m)
            self._pressing = None
