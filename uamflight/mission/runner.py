"""The mission as one TaskGroup: pipeline tasks, the setpoint streamer, and the phase sequence.

Every phase runs under a timeout on the mission clock. Whatever ends the sequence early, the vehicle
ends on the ground and disarmed if it can be: a refusal or an empty search returns to the take-off
point; a fault or timeout runs the configured failsafe (hold, then land in place or return and land).
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import Awaitable, Callable

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import LinkError, MissionAborted, ModelError, UamError
from uamflight.mission import phases
from uamflight.mission.context import Ctx
from uamflight.mission.guidance import Guidance, GuidanceLimits
from uamflight.mission.pipeline import Pipeline
from uamflight.mission.probing import probe
from uamflight.mission.result import MissionResult
from uamflight.ports import Arms, Clock, Flight

# Reasons that are the mission's own decision, not a fault: the vehicle flies home and lands there.
_GO_HOME_REASONS = (
    "no_roof",
    "incline_too_steep",
    "residual_too_high",
    "too_few_contacts",
    "unreachable",
    "degenerate_contacts",
    "operator_abort",
    "probe_start_unreachable",
    "shutdown_signal",  # SIGTERM/SIGINT in the air (the app's Lifecycle): home is the flat ground we know
    "low_battery",  # home is ~2 m away: shorter and safer than an autopilot landing on the roof's edge
)

PhaseHook = Callable[[str, float], None]


def _snake(name: str) -> str:
    """`JointLimitError` -> `joint_limit_error`: error classes as machine-readable reasons."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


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
        self._abort_why: tuple[str, str] | None = None
        self._ending = False

    @property
    def result(self) -> MissionResult:
        return self.ctx.result

    def abort(self, reason: str = "operator_abort", message: str = "abort requested by the operator") -> None:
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

    def _begin(self, name: str) -> None:
        now = self.ctx.clock.now()
        self.ctx.result.begin(name, now)
        if self._on_phase is not None:
            self._on_phase(name, now)

    async def _phase(self, name: str, coro: Awaitable[object]) -> object:
        self._begin(name)
        try:
            return await coro
        except TimeoutError as exc:
            raise MissionAborted(f"{name}_timeout", f"phase '{name}' timed out") from exc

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

    async def _safe_ending(self, reason: str) -> None:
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
        own = reason in _GO_HOME_REASONS or reason.endswith("_timeout")
        go_home = own or ctx.cfg.failsafe.action == "return_and_land"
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
            res.outcome, res.reason, res.message = "aborted", exc.reason, str(exc)
            if exc.reason == "operator_abort" and self._abort_why is not None:
                res.reason, res.message = self._abort_why
        except (LinkError, ModelError) as exc:
            res.outcome, res.reason, res.message = "aborted", _snake(type(exc).__name__), str(exc)
        else:
            return
        try:
            await self._safe_ending(res.reason)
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
