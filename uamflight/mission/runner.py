"""The mission as one TaskGroup: pipeline tasks, the setpoint streamer, and the phase sequence.

Every phase runs under a timeout on the mission clock. Whatever ends the sequence early, the vehicle
ends on the ground and disarmed if it can be: a refusal or an empty search returns to the take-off
point; a fault or timeout runs the configured failsafe (hold, then land in place or return and land).
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import LinkError, MissionAborted, ModelError, UamError
from uamflight.mission import phases
from uamflight.mission.context import Ctx
from uamflight.mission.guidance import Guidance, GuidanceLimits
from uamflight.mission.pipeline import Pipeline
from uamflight.mission.probing import probe
from uamflight.mission.result import MissionResult, PhaseName
from uamflight.ports import Arms, Clock, Flight
from uamflight.reasons import Reason

# The mission's own decisions and its timeouts: not a fault of a link, so the vehicle flies home (the only
# ground known to be flat) and lands there. Every other reason runs the configured failsafe.
GO_HOME: frozenset[Reason] = frozenset(
    {
        Reason.NO_ROOF,
        Reason.INCLINE_TOO_STEEP,
        Reason.RESIDUAL_TOO_HIGH,
        Reason.TOO_FEW_CONTACTS,
        Reason.UNREACHABLE,
        Reason.DEGENERATE_CONTACTS,
        Reason.OPERATOR_ABORT,
        Reason.PROBE_START_UNREACHABLE,
        Reason.SHUTDOWN_SIGNAL,  # SIGTERM/SIGINT in the air (the app's Lifecycle)
        Reason.LOW_BATTERY,  # home is ~2 m away: safer than an autopilot landing on the roof's edge
        # A phase ran out of time on the mission clock.
        Reason.PREFLIGHT_TIMEOUT,
        Reason.TAKEOFF_TIMEOUT,
        Reason.APPROACH_TIMEOUT,
        Reason.PROBE_TIMEOUT,
        Reason.PLAN_TIMEOUT,
        Reason.CONFIRM_TIMEOUT,
        Reason.ALIGN_TIMEOUT,
        Reason.SET_ARMS_TIMEOUT,
        Reason.LAND_TIMEOUT,
        # A servo transaction's deadline: it flew home by the former "*_timeout" suffix rule, and still does.
        Reason.SERVO_TIMEOUT,
    }
)

# The reason a phase ends with when its time on the mission clock runs out.
TIMED_OUT: dict[PhaseName, Reason] = {
    "preflight": Reason.PREFLIGHT_TIMEOUT,
    "takeoff": Reason.TAKEOFF_TIMEOUT,
    "approach": Reason.APPROACH_TIMEOUT,
    "probe": Reason.PROBE_TIMEOUT,
    "plan": Reason.PLAN_TIMEOUT,
    "confirm": Reason.CONFIRM_TIMEOUT,
    "align": Reason.ALIGN_TIMEOUT,
    "set_arms": Reason.SET_ARMS_TIMEOUT,
    "land": Reason.LAND_TIMEOUT,
}

PhaseHook = Callable[[str, float], None]


class Mission:
    def __init__(
        self,
        flight: Flight,
        arms: Arms,
        clock: Clock,
        vehicle: VehicleConfig,
        cfg: MissionConfig,
        on_phase: PhaseHook | None = None,
    ) -> None:
        guidance = Guidance(flight, clock, cfg.geofence, GuidanceLimits())
        pipeline = Pipeline(flight, arms, clock, vehicle, cfg)
        self.ctx = Ctx(flight, arms, clock, vehicle, cfg, guidance, pipeline, MissionResult())
        self._on_phase = on_phase
        self._abort_why: tuple[Reason, str] | None = None
        self._ending = False

    @property
    def result(self) -> MissionResult:
        return self.ctx.result

    def abort(
        self, reason: Reason = Reason.OPERATOR_ABORT, message: str = "abort requested by the operator"
    ) -> None:
        """Operator abort (telemetry command, signal): the running phase stops at its next tick.

        Ignored once the safe ending runs: it is already bringing the vehicle down, and an abort raised
        inside it would end it half way (in the air). The first request's reason is the one reported.
        """
        if self._ending:
            return
        if not self.ctx.abort_request.is_set():
            self._abort_why = (reason, message)
        self.ctx.abort_request.set()

    def confirm(self) -> None:
        self.ctx.confirm.set()

    def _begin(self, name: PhaseName) -> None:
        now = self.ctx.clock.now()
        self.ctx.result.begin(name, now)
        if self._on_phase is not None:
            self._on_phase(name, now)

    async def _phase(self, name: PhaseName, coro: Awaitable[object]) -> object:
        self._begin(name)
        try:
            return await coro
        except TimeoutError as exc:
            raise MissionAborted(TIMED_OUT[name], f"phase '{name}' timed out") from exc

    async def _sequence(self) -> None:
        ctx = self.ctx
        await self._phase("preflight", phases.preflight(ctx))
        await self._phase("takeoff", phases.takeoff(ctx))
        await self._phase("approach", phases.approach(ctx))
        await self._phase("probe", probe(ctx))
        lp = await self._phase("plan", phases.plan(ctx))
        if ctx.cfg.require_confirmation:
            await self._phase("confirm", phases.confirmation(ctx))
        await self._phase("align", phases.align(ctx, lp))  # type: ignore[arg-type]
        await self._phase("set_arms", phases.set_arms(ctx, lp))  # type: ignore[arg-type]
        await self._phase("land", phases.land(ctx, lp))  # type: ignore[arg-type]
        self._begin("done")
        ctx.result.outcome = "landed"

    async def _safe_ending(self, reason: Reason) -> None:
        ctx = self.ctx
        self._ending = True
        ctx.health_checks = False
        ctx.pipeline.disarm_detector()
        ctx.abort_request.clear()
        ctx.expect_offboard = False
        if not ctx.in_air():
            if ctx.flight.state().armed:
                await ctx.flight.disarm()
            ctx.result.disarmed = not ctx.flight.state().armed
            return
        self._begin("failsafe")
        if ctx.guidance.streaming or ctx.flight.state().mode == "offboard":
            ctx.guidance.hold_here()
        # Over a roof, the take-off point is the only ground known to be flat: the mission's own
        # decisions and timeouts fly home; a lost or refusing link follows the configured failsafe.
        go_home = reason in GO_HOME or ctx.cfg.failsafe.action == "return_and_land"
        if not go_home:
            hold_until = ctx.clock.now() + ctx.cfg.failsafe.hold_s
            while ctx.clock.now() < hold_until:
                ctx.guidance.beat()
                await ctx.clock.sleep(0.05)
        if go_home and ctx.flight.state().mode == "offboard":
            try:
                await phases.return_and_land(ctx)
            except (UamError, TimeoutError) as exc:
                # Blocked on the way home (under an unexpected roof, a stuck arm): an autopilot landing
                # where it is beats hovering until the battery is empty.
                ctx.result.message += f"; return home failed ({exc or type(exc).__name__}), landing in place"
                if not ctx.in_air():
                    return
            else:
                return
        await phases.land_in_place(ctx)

    async def _main(self) -> None:
        res = self.ctx.result
        try:
            await self._sequence()
        except MissionAborted as exc:
            reason, message = exc.reason, str(exc)
            if reason == Reason.OPERATOR_ABORT and self._abort_why is not None:
                reason, message = self._abort_why
        except (LinkError, ModelError) as exc:
            reason, message = exc.reason, str(exc)
        else:
            return
        res.outcome, res.reason, res.message = "aborted", reason, message
        try:
            await self._safe_ending(reason)
            self._begin("done")
        except (UamError, TimeoutError) as exc:
            res.outcome = "failed"
            res.message += f"; the safe ending failed too: {exc}"
            self.ctx.result.end_open_phase(self.ctx.clock.now())

    async def run(self) -> MissionResult:
        """Fly the mission; returns when the vehicle is down (or the world ended)."""
        ctx = self.ctx
        async with asyncio.TaskGroup() as tg:
            helpers = [
                tg.create_task(ctx.pipeline.run_gyro(), name="pipeline.gyro"),
                tg.create_task(ctx.pipeline.run_motors(), name="pipeline.motors"),
                tg.create_task(ctx.pipeline.run_arms(), name="pipeline.arms"),
                tg.create_task(ctx.guidance.run(), name="guidance.stream"),
            ]
            try:
                await self._main()
            finally:
                ctx.result.end_open_phase(ctx.clock.now())
                ctx.result.pipeline = ctx.pipeline.counters()
                for t in helpers:
                    t.cancel()
        return ctx.result
