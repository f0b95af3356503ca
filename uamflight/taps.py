"""Feed telemetry and the flight log from a running mission, off the control path.

A composition-level piece (it knows the mission and the telemetry adapters; neither knows the other):
the raw pipeline inputs go to the flight log through the pipeline's taps, everything else is sampled
by one task on the mission clock. Publishing and logging are bounded hand-offs that never block, and
any failure here is logged and counted, never raised into the flight.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

from uamflight.mission.pipeline import DetectorMarker, StrokeMarker
from uamflight.ports import ArmsSample, GyroSample, MotorSample
from uamflight.telemetry.messages import (
    ArmsMsg,
    CommandReply,
    ContactMsg,
    DetectorMsg,
    GyroMsg,
    HealthMsg,
    LandingMsg,
    LogMsg,
    MotorsMsg,
    Msg,
    ObserverMsg,
    PoseMsg,
    StateMsg,
    StrokeMsg,
    SurfaceMsg,
)

if TYPE_CHECKING:
    from uamflight.mission.runner import Mission
    from uamflight.telemetry.log import FlightLog
    from uamflight.telemetry.zenoh import Command, TelemetryPublisher

logger = logging.getLogger(__name__)
TAP_PERIOD_S = 0.01  # 100 Hz sampling; the publisher's per-topic rate limits decide what goes out


class MissionTap:
    def __init__(self, mission: Mission, publisher: TelemetryPublisher | None, log: FlightLog | None) -> None:
        self._m = mission
        self._pub = publisher
        self._log = log
        self._phase = ""
        self._n_contacts = 0
        self._n_rejected = 0
        self._plane_sent = False
        self._plan_sent = False
        self.errors = 0
        ctx = mission.ctx
        self._threshold = ctx.cfg.detector.threshold_nm
        if log is not None:
            ctx.pipeline.taps.append(self._raw)
        if publisher is not None:
            publisher.on_command("abort", self._cmd_abort)
            publisher.on_command("confirm", self._cmd_confirm)
            publisher.on_command("status", self._cmd_status)

    # --- commands (on the loop thread) -------------------------------------------------------------
    def _cmd_abort(self, cmd: Command) -> CommandReply:
        self._m.abort()
        self._emit(
            "log",
            LogMsg(t_s=self._m.ctx.clock.now(), level="warning", text=f"abort by {cmd.ground_station_id}"),
        )
        return CommandReply(ok=True, command="abort", message="aborting: the vehicle flies home and lands")

    def _cmd_confirm(self, cmd: Command) -> CommandReply:
        self._m.confirm()
        return CommandReply(ok=True, command="confirm", message="landing confirmed")

    def _cmd_status(self, cmd: Command) -> CommandReply:
        st = self._m.ctx.flight.state()
        res = self._m.result
        return CommandReply(
            ok=True,
            command="status",
            data={
                "phase": self._phase,
                "mode": st.mode,
                "armed": st.armed,
                "landed": st.landed,
                "contacts": len(res.contacts),
                "outcome": res.outcome if self._phase == "done" else "",
            },
        )

    # --- sampling ----------------------------------------------------------------------------------
    def _emit(self, topic: str, msg: Msg) -> None:
        try:
            if self._pub is not None:
                self._pub.publish(topic, msg)
            if self._log is not None:
                self._log.write(topic, msg)
        except Exception:  # telemetry never breaks the flight (DESIGN section 7)
            self.errors += 1
            logger.exception("telemetry tap: %s dropped", topic)

    def _raw(self, sample: object) -> None:
        log = self._log
        if log is None:
            return
        try:
            if isinstance(sample, GyroSample):
                log.write("raw/gyro", GyroMsg.from_sample(sample))
                log.write("raw/pose", PoseMsg.from_vehicle_state(self._m.ctx.flight.state()))
            elif isinstance(sample, MotorSample):
                log.write("raw/motors", MotorsMsg.from_sample(sample))
            elif isinstance(sample, ArmsSample):
                log.write("raw/arms", ArmsMsg.from_sample(sample))
            elif isinstance(sample, DetectorMarker):
                msg = DetectorMsg(t_s=sample.t_s, event=sample.kind, bias_nm=sample.bias_nm)
                log.write("raw/detector", msg)
            elif isinstance(sample, StrokeMarker):
                log.write("raw/stroke", StrokeMsg(t_s=sample.t_s, **sample.fields()))
        except Exception:
            self.errors += 1
            logger.exception("flight log tap dropped a sample")

    def sample(self) -> None:
        """One sampling step: streams at their rates, events when they appear."""
        ctx = self._m.ctx
        res = self._m.result
        t = ctx.clock.now()
        phase = res.phases[-1].name if res.phases else "idle"
        if phase != self._phase:
            self._phase = phase
            self._emit("log", LogMsg(t_s=t, level="info", text=f"phase {phase}"))
        # Stamped with the sampling time (the estimate itself updates at the autopilot's 50 Hz), so the
        # publisher's rate limit sees an even stream.
        st = ctx.flight.state()
        self._emit("state", StateMsg.from_vehicle_state(st, phase).model_copy(update={"t_s": t}))
        tau = ctx.pipeline.tau_nm
        self._emit(
            "observer",
            ObserverMsg.model_construct(
                t_s=t, tau_body_nm=tau, threshold_nm=self._threshold, armed=ctx.pipeline.detector.armed
            ),
        )
        if ctx.pipeline.last_arms is not None:
            self._emit("arms", ArmsMsg.from_sample(ctx.pipeline.last_arms))
        for c in res.contacts[self._n_contacts :]:
            self._emit(
                "contact",
                ContactMsg(
                    t_s=c.t_s,
                    arm=c.arm,
                    point_world_m=c.point_world_m,
                    tau_body_nm=c.tau_nm,
                    angle_deg=c.angle_deg,
                    onset_t_s=c.onset_t_s,
                ),
            )
        self._n_contacts = len(res.contacts)
        for r in res.rejected[self._n_rejected :]:
            self._emit(
                "contact",
                ContactMsg(t_s=r.t_s, arm=None, point_world_m=None, tau_body_nm=r.tau_nm, angle_deg=None),
            )
            self._emit("log", LogMsg(t_s=r.t_s, level="warning", text=f"contact rejected: {r.why}"))
        self._n_rejected = len(res.rejected)
        if res.plane is not None and not self._plane_sent:
            self._plane_sent = True
            p = res.plane
            self._emit(
                "surface",
                SurfaceMsg(
                    t_s=t,
                    normal_ned=p.normal,
                    centroid_ned_m=p.centroid_ned_m,
                    incline_deg=p.incline_deg,
                    heading_deg=p.downhill_heading_deg,
                    residual_m=p.residual_rms_m,
                    n_points=p.n_points,
                ),
            )
        if res.plan is not None and not self._plan_sent:
            self._plan_sent = True
            lp = res.plan
            self._emit(
                "landing",
                LandingMsg(
                    t_s=t,
                    approach_ned_m=lp.approach_ned_m,
                    touchdown_ned_m=lp.touchdown_ned_m,
                    yaw_deg=math.degrees(lp.yaw_rad),
                    incline_deg=lp.incline_deg,
                    ee_right_body_m=lp.ee_body_m["right"],
                    ee_left_body_m=lp.ee_body_m["left"],
                ),
            )

    def health(self) -> None:
        ctx = self._m.ctx
        st = ctx.flight.state()
        drops = dict(self._pub.stats.dropped) if self._pub is not None else {}
        log_drops = self._log.stats.dropped if self._log is not None else 0
        self._emit(
            "health",
            HealthMsg(
                t_s=ctx.clock.now(),
                links_ok={"flight": st.healthy, "mission": ctx.guidance.streaming},
                drops=drops,
                log_drops=log_drops,
                gyro_dropped=ctx.pipeline.counters()["gyro_dropped"],
            ),
        )

    async def run(self) -> None:
        """Sample until cancelled (the composition root cancels it after the mission)."""
        clock = self._m.ctx.clock
        n = 0
        while True:
            self.sample()
            if n % 50 == 0:
                self.health()
            n += 1
            await clock.sleep(TAP_PERIOD_S)
