"""Probing: strokes along the probing direction, raise-arm after a contact, the search pattern, 3-D mode.

A stroke advances one arm's end-effector along its probing direction with the detector armed; the
first localized contact that the pressing arm confirms ends it. The contacted arm is lifted out of the
way (`mission/lift.py`: back off, climb as far as its swing needs, raise) and the other arm probes on.
A stroke that reaches the workspace end without contact descends one search step and probes again,
down to the configured depth. In 3-D mode a third contact is taken after shifting the vehicle along its
body x axis, so the roof heading is measured, not assumed.
"""

from __future__ import annotations

import math

import numpy as np

from uamflight.config import ARM_SIDES, ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.free_air import HELD_UP_S, FreeAir, FreeAirMoves
from uamflight.mission.lift import Lift
from uamflight.mission.pipeline import DetectedContact, DetectedLoad, Pipeline, StrokeMarker
from uamflight.mission.record import MissionRecord
from uamflight.mission.refine import Refiner
from uamflight.mission.result import ConfirmedBy, ContactRecord
from uamflight.mission.vehicle_io import TICK_S, VehicleIO
from uamflight.model.blocked import BlockedChannel
from uamflight.model.frames import quat_to_matrix
from uamflight.model.registration import (
    Contact,
    Rejection,
    register_blocked,
    register_contact,
    register_load,
)
from uamflight.ports import Vec3
from uamflight.reasons import Reason

LATE_EVENT_WAIT_S = 0.3  # after the workspace end, a contact may still be on its way through the observer
_LOWEST_CLEARANCE_M = 0.05  # a raised arm stays at least this high above the roof it touched


def _add(a: Vec3, b: Vec3, k: float = 1.0) -> Vec3:
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2])


def _record(c: Contact) -> ContactRecord:
    return ContactRecord(
        c.arm, c.t_s, c.onset_t_s, c.point_world_m, c.p_e_body_m, c.tau_nm, c.angle_deg, c.method,
        q_rad=c.q_rad, q_wxyz=c.q_wxyz, force_n=c.force_n,
    )  # fmt: skip


class Prober:
    """The probing phase: the vehicle, the arms, the pipeline's events and the contacts being recorded."""

    def __init__(
        self,
        io: VehicleIO,
        arms: ArmMotion,
        pipeline: Pipeline,
        record: MissionRecord,
        vehicle: VehicleConfig,
        cfg: MissionConfig,
    ) -> None:
        self._io, self._arms, self._pipeline, self._record = io, arms, pipeline, record
        self._vehicle, self._cfg = vehicle, cfg
        self._lift = Lift(io, arms, vehicle, cfg)
        self._free = FreeAirMoves(io, arms, cfg)

    def contacts_needed(self) -> int:
        return 2 if self._cfg.mode_3d.enabled == "off" else 3

    def _register(self, detected: DetectedContact, active: list[ArmSide]) -> ContactRecord | None:
        """Localize an event; return the contact, or None (and keep why) when it must be rejected."""
        arms, st = detected.arms, detected.state
        joints = (
            None if arms is None else {s: (arms.side(s).q_rad, arms.side(s).qdot_rad_s) for s in ARM_SIDES}
        )
        got = register_contact(
            detected.event,
            joints,
            st.pos_ned_m,
            self._io.attitude(st.q_wxyz),
            self._vehicle,
            self._cfg,
            active,
            self._record.points(),
        )
        if isinstance(got, Rejection):
            self._record.reject(got.t_s, got.why, got.tau_nm)
            return None
        return _record(got)

    def _hold_arms(self, sides: list[ArmSide]) -> None:
        for s in sides:
            self._arms.command(s, self._arms.q_rad(s))

    def _next_contact(self, active: list[ArmSide]) -> tuple[ContactRecord, DetectedContact] | None:
        """The first queued event that localizes to an active arm (the others are rejected on the way)."""
        while not self._pipeline.events.empty():
            detected = self._pipeline.events.get_nowait()
            rec = self._register(detected, active)
            if rec is not None:
                return rec, detected
        return None

    def _next_load(self, active: list[ArmSide]) -> tuple[ContactRecord, DetectedLoad] | None:
        """The first queued load event that registers (on an active arm, not too close to a contact)."""
        while not self._pipeline.load_events.empty():
            d = self._pipeline.load_events.get_nowait()
            got = register_load(
                d.event, d.pos_ned_m, self._io.attitude(d.q_wxyz), d.tau_nm, self._cfg, active,
                self._record.points(),
            )  # fmt: skip
            if isinstance(got, Rejection):
                self._record.reject(got.t_s, got.why, got.tau_nm)
                continue
            return _record(got), d
        return None

    def _confirmed(self, rec: ContactRecord, by: ConfirmedBy) -> ContactRecord:
        t: float | None = None  # blocked: now
        if by == "residual":
            t = self._pipeline.confirmer.decided_t_s
        elif by == "load":
            t = self._pipeline.model.load_confirmer.decided_t_s
        rec.confirmed_t_s = self._io.clock.now() if t is None else t
        rec.confirmed_by = by
        return rec

    async def stroke(self, active: list[ArmSide], max_travel_m: float | None = None) -> ContactRecord | None:
        """Advance the active end-effectors to a confirmed, localized contact (returned) or the workspace end
        (or `max_travel_m` along the stroke: a refining stroke that knows where the roof should be).

        A torque contact is not taken at once: the stroke goes on, so the arm keeps pressing on what it
        touched, while the pipeline's confirmer watches the residual for probing.confirm_s (or the arm stops
        advancing: the blocked channel confirms it). An impulse in free air decays meanwhile: that event is
        rejected ("unconfirmed"), the detector re-armed, and the stroke goes on listening.
        """
        speed = self._cfg.probing.speed_m_s
        confirm = self._cfg.probing.confirm_s > 0.0
        targets: dict[ArmSide, Vec3] = {s: self._arms.ee_body(s) for s in active}
        steps_left = math.inf if max_travel_m is None else max_travel_m / (speed * TICK_S)
        dirs = {s: self._arms.probe_direction(s) for s in active}
        moving = list(active)
        ended_at: float | None = None
        progress = {s: BlockedChannel(self._cfg.probing, self._arms.ee_body(s), dirs[s]) for s in active}
        for s in active:
            self._pipeline.begin_stroke(s, self._arms.ee_body(s), dirs[s])
        pending: tuple[ContactRecord, DetectedContact] | None = None
        pending_load: tuple[ContactRecord, DetectedLoad] | None = None
        self._pipeline.arm_detector(quiet_start=True)
        try:
            while True:
                # The load channel first: its confirmation is the shorter (0.25 against 0.4 s).
                if pending_load is None:
                    pending_load = self._next_load(active)
                if pending_load is not None:
                    ev = pending_load[1].event
                    got = self._pipeline.load_verdict(ev)
                    if got:
                        self._hold_arms(active)
                        return self._confirmed(pending_load[0], "load")
                    if got is not None:
                        conf = self._pipeline.model.load_confirmer
                        why = conf.why if conf.event is ev and conf.why else "load_unconfirmed"
                        self._record.reject(ev.t_s, why, pending_load[0].tau_nm)
                        pending_load = None
                if pending is None:
                    pending = self._next_contact(active)
                    if pending is not None and not confirm:
                        self._hold_arms(active)
                        return pending[0]
                if pending is not None:
                    verdict = self._pipeline.verdict(pending[1].event)
                    if verdict:
                        self._hold_arms(active)
                        return self._confirmed(pending[0], "residual")
                    if verdict is not None:
                        rec = pending[0]
                        self._record.reject(rec.t_s, "unconfirmed", rec.tau_nm)
                        pending = None
                        self._pipeline.arm_detector()  # not latched on the impulse: the next touch counts
                for s in moving:
                    blocked = self._blocked(s, progress[s])
                    if blocked is not None:
                        self._hold_arms(active)
                        return blocked if pending is None else self._confirmed(pending[0], "blocked")
                steps_left -= 1
                for s in list(moving):
                    if steps_left < 0:
                        moving.remove(s)
                        self._pipeline.end_stroke(s, self._arms.ee_body(s))
                        continue
                    nxt = _add(targets[s], dirs[s], speed * TICK_S)
                    pivot = self._arms.pivot_body_m(s)
                    q = (
                        None
                        if math.dist(nxt, pivot) > self._arms.ee_reach_limit_m(s)
                        else self._arms.ik(s, nxt)
                    )
                    if q is None:
                        moving.remove(s)
                        self._pipeline.end_stroke(s, self._arms.ee_body(s))
                        continue
                    targets[s] = nxt
                    self._arms.command(s, q)
                if not moving and pending is None and pending_load is None:
                    ended_at = self._io.clock.now() if ended_at is None else ended_at
                    if self._io.clock.now() - ended_at > LATE_EVENT_WAIT_S:
                        return None
                await self._io.tick()
        finally:
            self._pipeline.disarm_detector()

    def _blocked(self, side: ArmSide, channel: BlockedChannel) -> ContactRecord | None:
        """A contact on the joint side (see `model.blocked`): the arm extends, the end-effector stays put;
        or the arm presses on something (the press guard)."""
        if not channel.enabled:
            return None
        now, p_w, p_b = self._io.clock.now(), self._arms.ee_world(side), self._arms.ee_body(side)
        q_rad, q_wxyz = self._arms.q_rad(side), self._io.attitude(self._io.flight.state().q_wxyz)
        # The exact replay re-runs the channel from these.
        self._pipeline.mark(StrokeMarker(now, "check", side, p_b, p_w, q_rad=q_rad, q_wxyz=q_wxyz))
        if not channel.update(now, p_w, p_b, self._pipeline.tau_nm):
            return None
        onset = now if channel.pressed or channel.still_since_s is None else channel.still_since_s
        got = register_blocked(
            side, now, onset, p_w, p_b, self._pipeline.tau_nm, self._cfg, self._record.points(),
            q_rad=q_rad, q_wxyz=q_wxyz,
        )  # fmt: skip
        return None if got is None else _record(got)

    async def run(self) -> None:
        """Gather the contacts (2, or 3 in 3-D mode), then refine while the plane is unsure (`Refiner`)."""
        origin: Vec3 = self._io.guidance.goal
        async with self._io.clock.timeout(self._cfg.timeouts.probe_s):
            await self._gather(origin)
            refiner = Refiner(
                self._io,
                self._arms,
                self.stroke,
                self._pipeline,
                self._record,
                self._vehicle,
                self._cfg,
                origin,
            )
            await refiner.run()
            phases = self._record.result.phases
            if (refiner.misses or refiner.skipped) and phases:
                misses, skipped = refiner.misses, refiner.skipped
                phases[-1].note = f"refining: {misses} strokes without contact, {skipped} spots skipped"

    async def _gather(self, base: Vec3) -> None:
        t = self._cfg.timeouts
        search = self._cfg.search
        tol = t.setpoint_tolerance_m
        yaw = math.radians(self._cfg.approach.yaw_deg)
        start = self._cfg.approach.probe_start_ned_m
        need = self.contacts_needed()
        first: ArmSide = "right" if self._cfg.probing.first_arm == "auto" else self._cfg.probing.first_arm
        # One arm at a time: two arms touching together give opposite roll torques that cancel (a level
        # roof touched by both end-effectors at once shows almost no residual), and one moving arm keeps
        # the localization unambiguous.
        pending: list[ArmSide] = [first, "left" if first == "right" else "right"]
        tried: set[ArmSide] = set()  # arms whose stroke at this height found nothing
        clearance: dict[ArmSide, float] = {}
        depth_at_contact: dict[ArmSide, float] = {}
        touched: dict[ArmSide, ContactRecord] = {}  # per arm, its contact (at this place)
        parked: set[ArmSide] = set()  # touched arms back at their stroke start, not raised yet
        # Per arm, its last stroke without a touch: (search depth, how far along it it went [m]).
        free_air: FreeAir = {}
        shifted = False
        while len(self._record.result.contacts) < need:
            untried = [a for a in pending if a not in tried]
            depth = base[2] - start[2]
            if not untried:
                # Search pattern: one step lower, as far as the depth and the raised arms allow.
                limit = search.max_depth_m
                for s_, c in clearance.items():
                    limit = min(limit, depth_at_contact[s_] + c - _LOWEST_CLEARANCE_M)
                raise_m = self._cfg.after_contact.raise_arm_m
                low = [a for a in parked if depth_at_contact[a] + clearance[a] - raise_m
                       < depth + search.step_down_m - 1e-9]  # fmt: skip
                if low:
                    # A parked arm would come closer than raise_arm_m to the roof it touched: raised now,
                    # as the seed did at once.
                    for a in low:
                        parked.discard(a)
                        clearance[a] = await self._lift.clear(touched[a], base, yaw)
                    continue
                if depth + search.step_down_m > limit + 1e-9:
                    if len(self._record.result.contacts) >= 2 and self._cfg.mode_3d.enabled == "auto":
                        return  # fall back to the paper's heading-aligned 2-point plane
                    raise MissionAborted(
                        Reason.NO_ROOF,
                        f"no contact within the search depth ({depth:.2f} of {search.max_depth_m} m)",
                    )
                base = (base[0], base[1], base[2] + search.step_down_m)
                # The next arm on its way through its known free air while the vehicle steps down: that
                # point is on the stroke it just went without a touch until the step, and one step lower
                # only at its end.
                self._free.send(pending[0], depth + search.step_down_m, free_air)
                try:
                    await self._io.goto(base, yaw, tol, HELD_UP_S)
                except TimeoutError:
                    # Held up on the way down: the searching arms back to their stroke starts, nothing
                    # taken as free air any more (they stroke the whole way from there), then down.
                    for a in list(free_air):
                        await self._arms.move_ee(a, self._cfg.probing.start_body_m[a], t.set_arms_s)
                    free_air.clear()
                    await self._io.goto(base, yaw, tol, t.probe_s)
                tried.clear()
                continue
            arm = untried[0]
            if arm in free_air:
                await self._free.skip(arm, depth, free_air)
            rec = await self.stroke([arm])
            if rec is None:
                start_b = self._cfg.probing.start_body_m[arm]
                d = self._arms.probe_direction(arm)
                end = self._arms.ee_body(arm)
                free_air[arm] = (depth, sum((end[i] - start_b[i]) * d[i] for i in range(3)))
                # The other arm may still reach the roof from here: the uphill side is higher. (Not parked
                # where its stroke one step lower begins: tried, one such arm 6 cm above the explored line
                # sat on a steep corrugated roof after the step down, another touched it in a gust.)
                tried.add(arm)
                # Back to its start while the next arm moves through its known free air (the detector is
                # off: no stroke is on).
                nxt = [a for a in pending if a not in tried]
                if nxt:
                    self._free.send(nxt[0], depth, free_air)
                await self._arms.move_ee(arm, start_b, t.set_arms_s)
                continue
            self._record.add_contact(rec)
            pending.remove(rec.arm)
            done = len(self._record.result.contacts) >= need
            depth_at_contact[rec.arm] = depth
            touched[rec.arm] = rec
            if not done and self._cfg.after_contact.short_lift:
                # Straight back along the stroke (free air) to its start: enough while the search stays
                # within that height of the touch (raised when it must go lower, above); the 3-D shift
                # next starts both arms there anyway.
                start_b = self._cfg.probing.start_body_m[rec.arm]
                await self._arms.move_ee(rec.arm, start_b, t.set_arms_s)
                clearance[rec.arm] = rec.p_e_body_m[2] - self._arms.ee_body(rec.arm)[2]
                parked.add(rec.arm)
            if rec.arm not in parked or (
                pending and clearance[rec.arm] < self._cfg.after_contact.raise_arm_m - 1e-3
            ):
                parked.discard(rec.arm)
                clearance[rec.arm] = await self._lift.clear(rec, base, yaw)
            if done:
                break
            if not pending and not shifted:
                # 3-D mode: move along the body x axis and probe again with the arm that touched first
                # (the shallower side), starting a little above the height where it touched.
                shifted = True
                again = self._record.result.contacts[0].arm
                R = quat_to_matrix(self._io.flight.state().q_wxyz)
                fwd = np.array([R[0, 0], R[1, 0], 0.0])
                fwd /= float(np.linalg.norm(fwd))
                s_m = self._cfg.mode_3d.shift_m
                z = max(start[2], start[2] + depth_at_contact[again] - 2 * search.step_down_m)
                base = (base[0] + s_m * float(fwd[0]), base[1] + s_m * float(fwd[1]), z)
                await self._lift_all()
                await self._io.goto(base, yaw, tol, t.probe_s)
                await self._io.wait(0.5)
                pending = [again]
                tried.clear()
                clearance.clear()
                depth_at_contact.clear()
                touched.clear()
                parked.clear()
                free_air.clear()  # another place: what was free air there says nothing here

    async def _lift_all(self) -> None:
        """Both end-effectors back to their stroke start points (before moving sideways)."""
        t = self._cfg.timeouts
        for s in ARM_SIDES:
            await self._arms.move_ee(s, self._cfg.probing.start_body_m[s], t.set_arms_s)
