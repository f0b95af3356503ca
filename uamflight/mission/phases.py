"""The mission phases other than probing: each a coroutine with a timeout on the mission clock.

Each takes the parts of the mission it uses: the vehicle (`VehicleIO`), the arms (`ArmMotion`), the
pipeline, the record being built (`MissionRecord`), the configs.
"""

from __future__ import annotations

import asyncio
import math

from uamflight.config import ARM_SIDES, ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import ArmsError, DegenerateGeometryError, FlightError, LandingRefused, MissionAborted
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.pipeline import DetectorMarker, Pipeline
from uamflight.mission.record import MissionRecord
from uamflight.mission.result import ContactRecord
from uamflight.mission.vehicle_io import TICK_S, VehicleIO
from uamflight.model.frames import Quat, euler_to_quat, matrix_to_euler, quat_to_matrix
from uamflight.model.landing import LandingPlan, plan_landing
from uamflight.model.roof_estimate import PlaneContact, estimate_roof
from uamflight.model.surface import Plane
from uamflight.ports import Vec3
from uamflight.reasons import Reason

TOUCHDOWN_HOLD_S = 0.4  # supported this long -> on the roof
TOUCHDOWN_GAP_M = 0.04  # the vehicle stays this far above a still-descending setpoint: it is supported


async def preflight(io: VehicleIO, arms: ArmMotion, pipeline: Pipeline, cfg: MissionConfig) -> None:
    """Links up, health, servos answering with torque on, arms stowed, on the ground and disarmed."""
    t = cfg.timeouts
    async with io.clock.timeout(t.preflight_s):
        await io.flight.connect()
        while not io.flight.state().healthy:
            await io.tick()
        st = io.flight.state()
        if st.armed or not st.landed:
            raise MissionAborted(
                Reason.NOT_ON_GROUND, "preflight needs the vehicle on the ground and disarmed"
            )
        await arms.enable()
        io.home_ned_m = st.pos_ned_m
        await arms.move_joints(arms.stowed(), timeout_s=t.preflight_s)
        if cfg.surface.level_from_ground:
            io.level_q = await _level_on_pad(io, cfg.surface.level_window_s)
            # The flight log carries it: the exact replay places the contacts with the same attitudes.
            pipeline.mark(DetectorMarker(io.clock.now(), "level", level_q_wxyz=io.level_q))


async def _level_on_pad(io: VehicleIO, window_s: float) -> Quat:
    """The mean roll and pitch of the attitude estimate while the vehicle stands on the pad."""
    await io.wait(0.5)  # the stance settles after the arms stowed
    rolls: list[float] = []
    pitches: list[float] = []
    until = io.clock.now() + window_s
    while io.clock.now() < until:
        roll, pitch, _ = matrix_to_euler(quat_to_matrix(io.flight.state().q_wxyz))
        rolls.append(roll)
        pitches.append(pitch)
        await io.tick()
    return euler_to_quat(sum(rolls) / len(rolls), sum(pitches) / len(pitches), 0.0)


async def takeoff(io: VehicleIO, cfg: MissionConfig) -> None:
    t = cfg.timeouts
    alt = cfg.takeoff_altitude_m
    async with io.clock.timeout(t.takeoff_s):
        await io.flight.arm()
        await io.flight.takeoff(alt)
        target_z = io.home_ned_m[2] - alt
        while True:
            st = io.flight.state()
            if abs(st.pos_ned_m[2] - target_z) < 0.1 and abs(st.vel_ned_m_s[2]) < 0.1:
                break
            await io.tick()
        # PX4 refuses offboard without a setpoint stream: start streaming where we are, then switch.
        io.guidance.hold_here()
        await io.wait(0.3)
        await io.alive_while(io.flight.start_offboard())
        io.checks.offboard_started()


async def approach(
    io: VehicleIO, arms: ArmMotion, pipeline: Pipeline, record: MissionRecord, cfg: MissionConfig
) -> None:
    """Fly to the probing start (climb first, then across), arms to the probing pose, zero the bias.

    The arms unfold to the probing pose on the way across and go down to their stroke starts at the
    probing start, or (approach.arms_out "before_crossing", as the seed did) do both above the take-off
    point: a probing start low over the roof then never has the stowed arms there.
    """
    t = cfg.timeouts
    start = cfg.approach.probe_start_ned_m
    yaw = math.radians(cfg.approach.yaw_deg)
    tol = t.setpoint_tolerance_m
    async with io.clock.timeout(t.approach_s):
        here = io.flight.state().pos_ned_m
        cruise_z = min(here[2], start[2])
        await io.goto((here[0], here[1], cruise_z), yaw, tol, t.approach_s)
        if cfg.approach.arms_out == "before_crossing":
            await _arms_to_probing_start(arms, cfg)
        else:
            # Unfolded on the way: every point of the probing pose's chain is above the stowed
            # end-effectors and the feet (body z 0.016 m at most against 0.11 m), so the vehicle's
            # lowest point over the roof does not change; the move to the stroke start waits for the start.
            for s in ARM_SIDES:
                arms.command(s, cfg.probing.pose_q_rad[s])
        await io.goto((start[0], start[1], cruise_z), yaw, tol, t.approach_s)
        await io.goto(start, yaw, tol, t.approach_s)
        if cfg.approach.arms_out == "at_start":
            await _arms_to_probing_start(arms, cfg)
        # Settle, then average the residual in this held pose: the bias of this pose, this battery.
        await io.wait(1.0)
        if cfg.observer.bias_calibration.enabled:
            window = cfg.observer.bias_calibration.window_s
            record.result.bias_nm = await pipeline.calibrate_bias(window, io.wait)


async def _arms_to_probing_start(arms: ArmMotion, cfg: MissionConfig) -> None:
    timeout_s = cfg.timeouts.approach_s
    await arms.move_joints(dict(cfg.probing.pose_q_rad), timeout_s=timeout_s)
    starts: dict[ArmSide, Vec3] = {}
    for s in ARM_SIDES:
        q = arms.ik(s, cfg.probing.start_body_m[s])
        if q is None:
            raise MissionAborted(
                Reason.PROBE_START_UNREACHABLE, f"{s} probing start point is outside the workspace"
            )
        starts[s] = q
    await arms.move_joints(starts, timeout_s=timeout_s)


def plane_contacts(contacts: list[ContactRecord]) -> list[PlaneContact]:
    return [PlaneContact(c.arm, c.point_world_m, c.p_e_body_m, c.q_rad, c.q_wxyz, c.tau_nm) for c in contacts]


def estimate_plane(io: VehicleIO, record: MissionRecord, vehicle: VehicleConfig, cfg: MissionConfig) -> Plane:
    """The roof plane from the contacts (outliers left out and marked on their records), with its interval.

    With the seed's yaw-only planner frame the interval is that of the world points: its larger error
    (the unapplied roll and pitch at each contact) is a model error, not one of the sources.
    """
    contacts = record.result.contacts
    if len(contacts) < cfg.landing.min_contacts:
        n, need = len(contacts), cfg.landing.min_contacts
        raise MissionAborted(Reason.TOO_FEW_CONTACTS, f"{n} contacts, need {need}")
    if len(contacts) >= 3:
        record.result.mode_3d = True
    st = io.flight.state()
    R = quat_to_matrix(io.attitude(st.q_wxyz))
    try:
        est = estimate_roof(plane_contacts(contacts), vehicle, cfg.surface, R, st.pos_ned_m)
    except DegenerateGeometryError as exc:
        raise MissionAborted(Reason.DEGENERATE_CONTACTS, f"contacts do not define a plane: {exc}") from exc
    for c in contacts:
        c.outlier_distance_m = None
    for o in est.outliers:
        contacts[o.index].outlier_distance_m = o.distance_m
    return est.plane


def check_confidence(plane: Plane, cfg: MissionConfig) -> None:
    """Refuse (plane_uncertain) a plane whose incline interval is wider than the landing allows."""
    limit = cfg.landing.max_incline_ci95_deg
    if limit is None:
        return
    ci = plane.incline_ci95_deg
    if ci is None or ci > limit:
        got = "unknown" if ci is None else f"+-{ci:.2f} deg"
        raise MissionAborted(
            Reason.PLANE_UNCERTAIN,
            f"incline {plane.incline_deg:.1f} deg {got} from {plane.n_points} contacts, "
            f"wider than landing.max_incline_ci95_deg {limit:g}",
        )


async def plan(
    io: VehicleIO, record: MissionRecord, vehicle: VehicleConfig, cfg: MissionConfig
) -> LandingPlan:
    async with io.clock.timeout(cfg.timeouts.plan_s):
        plane = estimate_plane(io, record, vehicle, cfg)
        record.set_plane(plane)
        try:
            lp = plan_landing(plane, vehicle, cfg.landing, cfg.surface, len(record.result.contacts))
        except LandingRefused as exc:
            raise MissionAborted(exc.reason, f"landing refused: {exc}") from exc
        check_confidence(plane, cfg)  # after the planner: a surely too steep roof says so
        record.set_plan(lp)
        return lp


async def confirmation(io: VehicleIO, confirmed: asyncio.Event, cfg: MissionConfig) -> None:
    """Optional operator gate before landing (`require_confirmation`)."""
    async with io.clock.timeout(cfg.timeouts.confirmation_s):
        while not confirmed.is_set():
            await io.tick()


async def align(io: VehicleIO, arms: ArmMotion, cfg: MissionConfig, lp: LandingPlan) -> None:
    """Climb to at least the approach height, fly across, turn and come down to the approach point.

    The last leg is over the contacts' centroid, at or above landing.approach_height_m over it, where no
    swing of the arms comes within 0.55 m of a roof the planner accepts (tests/model/test_swing.py), so
    they may swing to their landing pose meanwhile (`set_arms_in_flight`; during the crossing they
    disturbed its settling more than they saved)."""
    t = cfg.timeouts
    here = io.flight.state().pos_ned_m
    up = min(here[2], lp.approach_ned_m[2])
    async with io.clock.timeout(t.align_s):
        await io.goto((here[0], here[1], up), None, t.setpoint_tolerance_m, t.align_s)
        await io.goto(
            (lp.approach_ned_m[0], lp.approach_ned_m[1], up), None, t.setpoint_tolerance_m, t.align_s
        )
        if cfg.landing.set_arms_in_flight:
            for s in ARM_SIDES:
                arms.command(s, _landing_q(lp, s))
        await io.goto(lp.approach_ned_m, lp.yaw_rad, t.setpoint_tolerance_m, t.align_s)


def _landing_q(lp: LandingPlan, side: ArmSide) -> Vec3:
    q = lp.q_rad[side]
    return (float(q[0]), float(q[1]), float(q[2]))


async def set_arms(arms: ArmMotion, cfg: MissionConfig, lp: LandingPlan) -> None:
    """The arms in their landing pose (already on their way there when set during the align)."""
    targets: dict[ArmSide, Vec3] = {s: _landing_q(lp, s) for s in ARM_SIDES}
    await arms.move_joints(targets, timeout_s=cfg.timeouts.set_arms_s, tol_rad=0.01)


async def descend_and_touch_down(
    io: VehicleIO,
    record: MissionRecord,
    cfg: MissionConfig,
    target_ned_m: Vec3,
    yaw_rad: float | None,
    timeout_s: float,
    planned: bool = False,
) -> None:
    """Descend at the landing speed to below `target`, detect touchdown, land and disarm.

    `planned`: the target comes from the estimated plane, so the way down to slow_above_touchdown_m over
    it is known free and flown at fast_descend_speed_m_s (the setpoint does not stop there: it goes on
    at the landing speed, and the vehicle slows as it follows)."""
    ld = cfg.landing
    speed = ld.descend_speed_m_s
    below: Vec3 = (target_ned_m[0], target_ned_m[1], target_ned_m[2] + 0.3)
    async with io.clock.timeout(timeout_s):
        slow_z = target_ned_m[2] - ld.slow_above_touchdown_m
        if planned and ld.fast_descend_speed_m_s > speed and io.flight.state().pos_ned_m[2] < slow_z:
            fast_goal: Vec3 = (target_ned_m[0], target_ned_m[1], slow_z)
            io.guidance.set_goal(fast_goal, yaw_rad, ld.fast_descend_speed_m_s)
            while not io.guidance.setpoint_at_goal():
                await io.tick()
        io.guidance.set_goal(below, yaw_rad, speed)
        supported_s = 0.0
        while supported_s < TOUCHDOWN_HOLD_S:
            st = io.flight.state()
            sp_below = io.guidance.goal[2] - st.pos_ned_m[2]
            if st.landed or (
                abs(st.vel_ned_m_s[2]) < 0.03
                and st.pos_ned_m[2] > target_ned_m[2] - 0.15
                and sp_below > TOUCHDOWN_GAP_M
            ):
                supported_s += TICK_S
            else:
                supported_s = 0.0
            await io.tick()
        io.checks.leaving_offboard()
        await io.flight.land()
        while not io.flight.state().landed:
            await io.tick()
        if io.flight.state().armed:
            await io.flight.disarm()
    record.result.touched_down = True
    record.result.disarmed = not io.flight.state().armed


async def land(io: VehicleIO, record: MissionRecord, cfg: MissionConfig, lp: LandingPlan) -> None:
    await descend_and_touch_down(
        io, record, cfg, lp.touchdown_ned_m, lp.yaw_rad, cfg.timeouts.land_s, planned=True
    )


async def return_and_land(io: VehicleIO, arms: ArmMotion, record: MissionRecord, cfg: MissionConfig) -> None:
    """Climb clear, fly back over the take-off point with the arms stowed, and land there."""
    t = cfg.timeouts
    here = io.flight.state().pos_ned_m
    safe_z = min(
        here[2] - 0.3,
        io.home_ned_m[2] - cfg.takeoff_altitude_m,
        cfg.approach.probe_start_ned_m[2] - 0.3,
    )
    tol = 0.1
    await io.goto((here[0], here[1], safe_z), None, tol, t.align_s)
    await arms.move_joints(arms.stowed(), timeout_s=t.set_arms_s)
    home = io.home_ned_m
    await io.goto((home[0], home[1], safe_z), None, tol, t.align_s)
    await descend_and_touch_down(io, record, cfg, (home[0], home[1], home[2]), None, t.land_s)


def _motors_off(io: VehicleIO) -> bool:
    """A live link says the vehicle is disarmed (after an autopilot reboot, its own failsafe's disarm)."""
    st = io.flight.state()
    return st.healthy and not st.armed


async def land_in_place(io: VehicleIO, arms: ArmMotion, record: MissionRecord, cfg: MissionConfig) -> None:
    """Autopilot landing where the vehicle is (the configured failsafe), arms stowed first if possible."""
    t = cfg.timeouts
    try:
        await arms.move_joints(arms.stowed(), timeout_s=t.set_arms_s)
    except (ArmsError, TimeoutError) as exc:
        # A lost or stuck servo cannot stow: land with the arms as they are rather than not at all.
        record.result.message += f"; arms not stowed ({exc})"
    finally:
        io.checks.leaving_offboard()
        await _autopilot_land(io, record, t.land_s)


async def _autopilot_land(io: VehicleIO, record: MissionRecord, land_s: float) -> None:
    if _motors_off(io):
        record.result.message += "; the autopilot reports it disarmed: nothing to land"
        record.result.disarmed = True
        return
    try:
        await io.flight.land()
    except FlightError:
        # An autopilot back from a reboot during the landing command is disarmed: down, or falling.
        if not _motors_off(io):
            raise
        record.result.message += "; the autopilot came back disarmed: nothing to land"
        record.result.disarmed = True
        return
    async with io.clock.timeout(land_s):
        while not io.flight.state().landed:
            io.guidance.beat()
            await io.clock.sleep(TICK_S)
    if io.flight.state().armed:
        await io.flight.disarm()
    record.result.disarmed = not io.flight.state().armed
