"""The mission as one TaskGroup: pipeline tasks, the setpoint streamer, and the phase sequence.

Every phase runs under a timeout on the mission clock. Whatever ends the sequence early, the vehicle
ends on the ground and disarmed if it can be: a refusal or an empty search returns to the take-off
point; a fault or timeout runs the configured failsafe (hold, then land in place or return and land).

Outside the mission (telemetry, the watchdog, the SITL reports) read `status()`, `events()` and
`observer_trace()`; the parts (`io`, `arms`, `pipeline`, `record`) are the phases' and the unit tests'.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import LinkError, MissionAborted, ModelError, UamError
from uamflight.mission import phases
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.guidance import Guidance, GuidanceLimits
from uamflight.mission.pipeline import Pipeline
from uamflight.mission.probing import Prober
from uamflight.mission.record import MissionRecord
from uamflight.mission.result import MissionResult, PhaseName
from uamflight.mission.status import EVENT_QUEUE_SIZE, EventFeed, EventQueue, MissionStatus, ObserverTrace
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.ports import Arms, Clock, Flight
from uamflight.reasons import Reason

logger = logging.getLogger(__name__)

# The mission's own decisions and its timeouts: not a fault of a link, so the vehicle flies home (the only
# ground known to be flat) and lands there. Every other reason runs the configured failsafe.
GO_HOME: frozenset[Reason] = frozenset(
    {
        Reason.NO_ROOF,
        Reason.INCLINE_TOO_STEEP,
        Reason.RESIDUAL_TOO_HIGH,
        Reason.PLANE_UNCERTAIN,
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


@dataclass(frozen=True)
class MissionPorts:
    """The ports the mission was built on (the service's ground stop acts on them once it is cancelled)."""

    flight: Flight
    arms: Arms
    clock: Clock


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
        self.config = cfg
        self.ports = MissionPorts(flight, arms, clock)
        self._vehicle = vehicle
        self.pipeline = Pipeline(flight, arms, clock, vehicle, cfg)
        guidance = Guidance(flight, clock, cfg.geofence, GuidanceLimits())
        self.io = VehicleIO(flight, clock, guidance, cfg.battery, lambda: self.pipeline.last_arms)
        self.arms = ArmMotion(arms, vehicle, cfg.probing, self.io)
        self._feed = EventFeed()
        self.record = MissionRecord(clock, self._feed)
        self._confirmed = asyncio.Event()
        self._on_phase = on_phase
        self._abort_why: tuple[Reason, str] | None = None
        self._ending = False
        self._ended = False

    # --- what the outside reads --------------------------------------------------------------------
    @property
    def result(self) -> MissionResult:
        return self.record.result

    @property
    def vehicle(self) -> VehicleConfig:
        return self._vehicle

    def status(self, *, counters: bool = True) -> MissionStatus:
        """`counters=False`: without the pipeline's counters (their latency quantiles are the dearest part
        of a snapshot, and the 100 Hz telemetry sampling does not show them)."""
        res, p, g = self.record.result, self.pipeline, self.io.guidance
        return MissionStatus(
            t_s=self.io.clock.now(),
            phase=res.phases[-1].name if res.phases else "idle",
            outcome=res.outcome if self._ended else "",
            reason=res.reason,
            vehicle=self.io.flight.state(),
            last_beat_s=g.last_beat_s,
            streaming=g.streaming,
            setpoints_sent=g.sent,
            detector_armed=p.detector.armed,
            tau_body_nm=p.tau_nm,
            arms=p.last_arms,
            contacts=len(res.contacts),
            rejected=len(res.rejected),
            counters=p.counters() if counters else {},
        )

    def events(self, maxlen: int = EVENT_QUEUE_SIZE) -> EventQueue:
        """A queue of the mission's events from now on (see `mission.status` for why it drops the oldest)."""
        return self._feed.subscribe(maxlen)

    def observer_trace(self) -> ObserverTrace:
        """The observer's residual and the detector state so far, decimated (a copy)."""
        tr = self.pipeline.trace
        return ObserverTrace(tuple(tr.t_s), tuple(tr.tau_nm), tuple(tr.armed))

    def tap_raw(self, tap: Callable[[object], None]) -> None:
        """Call `tap` with every raw pipeline input and mission marker (the flight log); must not block."""
        self.pipeline.taps.append(tap)

    # --- what the outside asks ---------------------------------------------------------------------
    def abort(
        self, reason: Reason = Reason.OPERATOR_ABORT, message: str = "abort requested by the operator"
    ) -> None:
        """Operator abort (telemetry command, signal): the running phase stops at its next tick.

        Ignored once the safe ending runs: it is already bringing the vehicle down, and an abort raised
        inside it would end it half way (in the air). The first request's reason is the one reported.
        """
        if self._ending:
            return
        if not self.io.abort_request.is_set():
            self._abort_why = (reason, message)
        self.io.abort_request.set()

    def confirm(self) -> None:
        self._confirmed.set()

    def stopped_on_ground(self, message: str, disarmed: bool) -> None:
        """The service stopped the mission before take-off (a stop signal): record it as the outcome."""
        res = self.record.result
        self.record.end_open_phase()
        res.outcome, res.reason, res.message, res.disarmed = (
            "aborted",
            Reason.SHUTDOWN_SIGNAL,
            message,
            disarmed,
        )
        self._ended = True
        self.record.ended()

    # --- the run -----------------------------------------------------------------------------------
    def _begin(self, name: PhaseName) -> None:
        now = self.record.begin(name)
        if self._on_phase is not None:
            self._on_phase(name, now)

    async def _phase(self, name: PhaseName, coro: Awaitable[object]) -> object:
        self._begin(name)
        try:
            return await coro
        except TimeoutError as exc:
            raise MissionAborted(TIMED_OUT[name], f"phase '{name}' timed out") from exc

    async def _sequence(self) -> None:
        io, arms, rec, cfg, vehicle = self.io, self.arms, self.record, self.config, self._vehicle
        await self._phase("preflight", phases.preflight(io, arms, self.pipeline, cfg))
        await self._phase("takeoff", phases.takeoff(io, cfg))
        await self._phase("approach", phases.approach(io, arms, self.pipeline, rec, cfg))
        await self._phase("probe", Prober(io, arms, self.pipeline, rec, vehicle, cfg).run())
        lp = await self._phase("plan", phases.plan(io, rec, vehicle, cfg))
        if cfg.require_confirmation:
            await self._phase("confirm", phases.confirmation(io, self._confirmed, cfg))
        await self._phase("align", phases.align(io, arms, cfg, lp))  # type: ignore[arg-type]
        await self._phase("set_arms", phases.set_arms(arms, cfg, lp))  # type: ignore[arg-type]
        await self._phase("land", phases.land(io, rec, cfg, lp))  # type: ignore[arg-type]
        self._begin("done")
        rec.result.outcome = "landed"

    async def _safe_ending(self, reason: Reason) -> None:
        io, cfg, res = self.io, self.config, self.record.result
        self._ending = True
        io.checks.safe_ending()
        self.pipeline.disarm_detector()
        io.abort_request.clear()
        if not io.in_air():
            if io.flight.state().armed:
                await io.flight.disarm()
            res.disarmed = not io.flight.state().armed
            return
        self._begin("failsafe")
        if io.guidance.streaming or io.flight.state().mode == "offboard":
            io.guidance.hold_here()
        # Over a roof, the take-off point is the only ground known to be flat: the mission's own
        # decisions and timeouts fly home; a lost or refusing link follows the configured failsafe.
        go_home = reason in GO_HOME or cfg.failsafe.action == "return_and_land"
        if not go_home:
            hold_until = io.clock.now() + cfg.failsafe.hold_s
            while io.clock.now() < hold_until:
                io.guidance.beat()
                await io.clock.sleep(0.05)
        if go_home and io.flight.state().mode == "offboard":
            try:
                await phases.return_and_land(io, self.arms, self.record, cfg)
            except (UamError, TimeoutError) as exc:
                # Blocked on the way home (under an unexpected roof, a stuck arm): an autopilot landing
                # where it is beats hovering until the battery is empty.
                res.message += f"; return home failed ({exc or type(exc).__name__}), landing in place"
                if not io.in_air():
                    return
            else:
                return
        await phases.land_in_place(io, self.arms, self.record, cfg)

    async def _main(self) -> None:
        res = self.record.result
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
            self.record.end_open_phase()

    async def _stream(self, name: str, coro: Awaitable[None]) -> None:
        """A stream task of the mission: a link that dies under it (an unplugged servo adapter, a gyro
        stream that raised) is the mission's abort with the error's reason, so the safe ending brings the
        vehicle down; raised into the TaskGroup it would cancel the mission in the air."""
        try:
            await coro
        except LinkError as exc:
            logger.exception("%s ended; the mission ends safely", name)
            self.abort(exc.reason, f"{name} ended: {exc}")

    async def run(self) -> MissionResult:
        """Fly the mission; returns when the vehicle is down (or the world ended)."""
        p = self.pipeline
        async with asyncio.TaskGroup() as tg:
            streams: list[tuple[str, Awaitable[None]]] = [
                ("pipeline.gyro", p.run_gyro()),
                ("pipeline.motors", p.run_motors()),
                ("pipeline.arms", p.run_arms()),
                ("guidance.stream", self.io.guidance.run()),
            ]
            helpers = [tg.create_task(self._stream(name, coro), name=name) for name, coro in streams]
            try:
                await self._main()
            finally:
                self.record.end_open_phase()
                self.record.result.pipeline = p.counters()
                for t in helpers:
                    t.cancel()
        self._ended = True
        self.record.ended()
        return self.record.result
