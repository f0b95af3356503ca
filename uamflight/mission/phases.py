"""The mission phases other than probing: each a coroutine with a timeout on the mission clock."""

from __future__ import annotations

import math

from uamflight.config import ARM_SIDES, ArmSide
from uamflight.errors import ArmsError, DegenerateGeometryError, LandingRefused, MissionAborted
from uamflight.mission.context import TICK_S, Ctx
from uamflight.model.frames import quat_to_matrix
from uamflight.model.landing import LandingPlan, plan_landing
from uamflight.model.registration import estimate_plane as estimate_roof_plane
from uamflight.model.surface import Plane
from uamflight.ports import Vec3
from uamflight.reasons import Reason

TOUCHDOWN_HOLD_S = 0.4  # supported this long -> on the roof
TOUCHDOWN_GAP_M = 0.04  # the vehicle stays this far above a still-descending setpoint: it is supported


def stowed(ctx: Ctx) -> dict[ArmSide, Vec3]:
    return {s: ctx.vehicle.arms[s].stowed_q_rad for s in ARM_SIDES}


async def preflight(ctx: Ctx) -> None:
    """Links up, health, servos answering with torque on, arms stowed, on the ground and disarmed."""
    t = ctx.cfg.timeouts
    async with ctx.clock.timeout(t.preflight_s):
        await ctx.flight.connect()
        while not ctx.flight.state().healthy:
            await ctx.tick()
        st = ctx.flight.state()
        if st.armed or not st.landed:
            raise MissionAborted(
                Reason.NOT_ON_GROUND, "preflight needs the vehicle on the ground and disarmed"
            )
        await ctx.arms.enable()
        ctx.home_ned_m = st.pos_ned_m
        await ctx.move_joints(stowed(ctx), timeout_s=t.preflight_s)


async def takeoff(ctx: Ctx) -> None:
    t = ctx.cfg.timeouts
    alt = ctx.cfg.takeoff_altitude_m
    async with ctx.clock.timeout(t.takeoff_s):
        await ctx.flight.arm()
        await ctx.flight.takeoff(alt)
        target_z = ctx.home_ned_m[2] - alt
        while True:
            st = ctx.flight.state()
            if abs(st.pos_ned_m[2] - target_z) < 0.1 and abs(st.vel_ned_m_s[2]) < 0.1:
                break
            await ctx.tick()
        # PX4 refuses offboard without a setpoint stream: start streaming where we are, then switch.
        ctx.guidance.hold_here()
        await ctx.wait(0.3)
        await ctx.flight.start_offboard()
        ctx.expect_offboard = True


async def approach(ctx: Ctx) -> None:
    """Fly to the probing start (climb first, then across), arms to the probing pose, zero the bias."""
    t = ctx.cfg.timeouts
    start = ctx.cfg.approach.probe_start_ned_m
    yaw = math.radians(ctx.cfg.approach.yaw_deg)
    tol = t.setpoint_tolerance_m
    async with ctx.clock.timeout(t.approach_s):
        here = ctx.flight.state().pos_ned_m
        cruise_z = min(here[2], start[2])
        await ctx.goto((here[0], here[1], cruise_z), yaw, tol, t.approach_s)
        await ctx.goto((start[0], start[1], cruise_z), yaw, tol, t.approach_s)
        await ctx.goto(start, yaw, tol, t.approach_s)
        await ctx.move_joints(dict(ctx.cfg.probing.pose_q_rad), timeout_s=t.approach_s)
        starts: dict[ArmSide, Vec3] = {}
        for s in ARM_SIDES:
            q = ctx.ik(s, ctx.cfg.probing.start_body_m[s])
            if q is None:
                raise MissionAborted(
                    Reason.PROBE_START_UNREACHABLE, f"{s} probing start point is outside the workspace"
                )
            starts[s] = q
        await ctx.move_joints(starts, timeout_s=t.approach_s)
        # Settle, then average the residual in this held pose: the bias of this pose, this battery.
        await ctx.wait(1.0)
        if ctx.cfg.observer.bias_calibration.enabled:
            window = ctx.cfg.observer.bias_calibration.window_s
            ctx.result.bias_nm = await ctx.pipeline.calibrate_bias(window, ctx.wait)


def estimate_plane(ctx: Ctx) -> Plane:
    contacts = ctx.result.contacts
    if len(contacts) < ctx.cfg.landing.min_contacts:
        n, need = len(contacts), ctx.cfg.landing.min_contacts
        raise MissionAborted(Reason.TOO_FEW_CONTACTS, f"{n} contacts, need {need}")
    if len(contacts) >= 3:
        ctx.result.mode_3d = True
    R = quat_to_matrix(ctx.flight.state().q_wxyz)
    try:
        return estimate_roof_plane(
            [c.point_world_m for c in contacts],
            [ctx.vehicle.arms[c.arm].end_effector_radius_m for c in contacts],
            (float(R[0, 0]), float(R[1, 0]), float(R[2, 0])),
        )
    except DegenerateGeometryError as exc:
        raise MissionAborted(Reason.DEGENERATE_CONTACTS, f"contacts do not define a plane: {exc}") from exc


async def plan(ctx: Ctx) -> LandingPlan:
    async with ctx.clock.timeout(ctx.cfg.timeouts.plan_s):
        plane = estimate_plane(ctx)
        ctx.result.plane = plane
        try:
            lp = plan_landing(plane, ctx.vehicle, ctx.cfg.landing, ctx.cfg.surface, len(ctx.result.contacts))
        except LandingRefused as exc:
            raise MissionAborted(exc.reason, f"landing refused: {exc}") from exc
        ctx.result.plan = lp
        return lp


async def confirmation(ctx: Ctx) -> None:
    """Optional operator gate before landing (`require_confirmation`)."""
    async with ctx.clock.timeout(ctx.cfg.timeouts.confirmation_s):
        while not ctx.confirm.is_set():
            await ctx.tick()


async def align(ctx: Ctx, lp: LandingPlan) -> None:
    t = ctx.cfg.timeouts
    here = ctx.flight.state().pos_ned_m
    up = min(here[2], lp.approach_ned_m[2])
    async with ctx.clock.timeout(t.align_s):
        await ctx.goto((here[0], here[1], up), None, t.setpoint_tolerance_m, t.align_s)
        await ctx.goto(
            (lp.approach_ned_m[0], lp.approach_ned_m[1], up), None, t.setpoint_tolerance_m, t.align_s
        )
        await ctx.goto(lp.approach_ned_m, lp.yaw_rad, t.setpoint_tolerance_m, t.align_s)


async def set_arms(ctx: Ctx, lp: LandingPlan) -> None:
    targets: dict[ArmSide, Vec3] = {s: tuple(float(v) for v in lp.q_rad[s]) for s in ARM_SIDES}  # type: ignore[misc]
    await ctx.move_joints(targets, timeout_s=ctx.cfg.timeouts.set_arms_s, tol_rad=0.01)


async def descend_and_touch_down(
    ctx: Ctx, target_ned_m: Vec3, yaw_rad: float | None, timeout_s: float
) -> None:
    """Descend at the landing speed to below `target`, detect touchdown, land and disarm."""
    speed = ctx.cfg.landing.descend_speed_m_s
    below: Vec3 = (target_ned_m[0], target_ned_m[1], target_ned_m[2] + 0.3)
    async with ctx.clock.timeout(timeout_s):
        ctx.guidance.set_goal(below, yaw_rad, speed)
        supported_s = 0.0
        while supported_s < TOUCHDOWN_HOLD_S:
            st = ctx.flight.state()
            sp_below = ctx.guidance.goal[2] - st.pos_ned_m[2]
            if st.landed or (
                abs(st.vel_ned_m_s[2]) < 0.03
                and st.pos_ned_m[2] > target_ned_m[2] - 0.15
                and sp_below > TOUCHDOWN_GAP_M
            ):
                supported_s += TICK_S
            else:
                supported_s = 0.0
            await ctx.tick()
        ctx.expect_offboard = False
        await ctx.flight.land()
        while not ctx.flight.state().landed:
            await ctx.tick()
        if ctx.flight.state().armed:
            await ctx.flight.disarm()
    ctx.result.touched_down = True
    ctx.result.disarmed = not ctx.flight.state().armed


async def land(ctx: Ctx, lp: LandingPlan) -> None:
    await descend_and_touch_down(ctx, lp.touchdown_ned_m, lp.yaw_rad, ctx.cfg.timeouts.land_s)


async def return_and_land(ctx: Ctx) -> None:
    """Climb clear, fly back over the take-off point with the arms stowed, and land there."""
    t = ctx.cfg.timeouts
    here = ctx.flight.state().pos_ned_m
    safe_z = min(
        here[2] - 0.3,
        ctx.home_ned_m[2] - ctx.cfg.takeoff_altitude_m,
        ctx.cfg.approach.probe_start_ned_m[2] - 0.3,
    )
    tol = 0.1
    await ctx.goto((here[0], here[1], safe_z), None, tol, t.align_s)
    await ctx.move_joints(stowed(ctx), timeout_s=t.set_arms_s)
    home = ctx.home_ned_m
    await ctx.goto((home[0], home[1], safe_z), None, tol, t.align_s)
    await descend_and_touch_down(ctx, (home[0], home[1], home[2]), None, t.land_s)


async def land_in_place(ctx: Ctx) -> None:
    """Autopilot landing where the vehicle is (the configured failsafe), arms stowed first if possible."""
    t = ctx.cfg.timeouts
    try:
        await ctx.move_joints(stowed(ctx), timeout_s=t.set_arms_s)
    except (ArmsError, TimeoutError) as exc:
        # A lost or stuck servo cannot stow: land with the arms as they are rather than not at all.
        ctx.result.message += f"; arms not stowed ({exc})"
    finally:
        ctx.expect_offboard = False
        await ctx.flight.land()
        async with ctx.clock.timeout(t.land_s):
            while not ctx.flight.state().landed:
                ctx.guidance.beat()
                await ctx.clock.sleep(TICK_S)
        if ctx.flight.state().armed:
            await ctx.flight.disarm()
        ctx.result.disarmed = not ctx.flight.state().armed
