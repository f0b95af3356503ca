"""Feed telemetry and the flight log from a running mission, off the control path.

A composition-level piece (it knows the mission and the telemetry adapters; neither knows the other):
the raw pipeline inputs go to the flight log through `Mission.tap_raw`; the streams (state, observer,
arms, health) are sampled from `Mission.status()` by one task on the mission clock, and the events
(phases, contacts, rejections, plane, plan) come from the mission's event queue, drained at each sample.
Publishing and logging are bounded hand-offs that never block, and any failure here is logged and
counted, never raised into the flight.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

from uamflight.mission.pipeline import DetectorMarker, StrokeMarker
from uamflight.mission.status import (
    ContactRegistered,
    ContactRejected,
    LandingPlanned,
    MissionEvent,
    PhaseBegan,
    PlaneEstimated,
)
from uamflight.ports import ArmsSample, GyroSample, MotorSample
from uamflight.telemetry.messages import (
    CommandReply,
    ContactMsg,
    DetectorMsg,
    HealthMsg,
    LandingMsg,
    LogMsg,
    Msg,
    StreamsSample,
    StrokeMsg,
    SurfaceMsg,
    stream_messages,
)

if TYPE_CHECKING:
    from uamflight.mission.runner import Mission
    from uamflight.telemetry.foxglove_live import FoxgloveLive
    from uamflight.telemetry.log import FlightLog
    from uamflight.telemetry.zenoh import Command, TelemetryPublisher

logger = logging.getLogger(__name__)
TAP_PERIOD_S = 0.01  # 100 Hz sampling; the publisher's per-topic rate limits decide what goes out


class MissionTelemetry:
    def __init__(
        self,
        mission: Mission,
        publisher: TelemetryPublisher | None,
        log: FlightLog | None,
        live: FoxgloveLive | None = None,
    ) -> None:
        self._m = mission
        self._pub = publisher
        self._log = log
        self._live = live  # a live Foxglove view (SITL): the streams and events, not the raw inputs
        self._events = mission.events()  # subscribed before the run: every event of it
        self._events_dropped = 0
        self._clock = mission.ports.clock
        self._flight = mission.ports.flight  # the raw pose beside each gyro sample (read there, not here)
        self.errors = 0
        self._threshold = mission.config.detector.threshold_nm
        if log is not None:
            mission.tap_raw(self._raw)
        if publisher is not None:
            publisher.on_command("abort", self._cmd_abort)
            publisher.on_command("confirm", self._cmd_confirm)
            publisher.on_command("status", self._cmd_status)

    # --- commands (on the loop thread) -------------------------------------------------------------
    def _cmd_abort(self, cmd: Command) -> CommandReply:
        self._m.abort()
        self._emit(
            "log",
            LogMsg(t_s=self._clock.now(), level="warning", text=f"abort by {cmd.ground_station_id}"),
        )
        return CommandReply(ok=True, command="abort", message="aborting: the vehicle flies home and lands")

    def _cmd_confirm(self, cmd: Command) -> CommandReply:
        self._m.confirm()
        return CommandReply(ok=True, command="confirm", message="landing confirmed")

    def _cmd_status(self, cmd: Command) -> CommandReply:
        status = self._m.status()
        st = status.vehicle
        return CommandReply(
            ok=True,
            command="status",
            data={
                "phase": status.phase,
                "mode": st.mode,
                "armed": st.armed,
                "landed": st.landed,
                "contacts": status.contacts,
                "outcome": status.outcome,
            },
        )

    # --- sampling ----------------------------------------------------------------------------------
    def _emit(self, topic: str, msg: Msg, *, log: bool = True) -> None:
        try:
            if self._pub is not None:
                self._pub.publish(topic, msg)
            if log and self._log is not None:
                self._log.write(topic, msg)
            if self._live is not None:
                self._live.write(topic, msg)
        except Exception:  # telemetry never breaks the flight (DESIGN section 7)
            self.errors += 1
            logger.exception("telemetry tap: %s dropped", topic)

    def _write_log(self, topic: str, record: StreamsSample) -> None:
        assert self._log is not None
        try:
            self._log.write(topic, record)
        except Exception:
            self.errors += 1
            logger.exception("flight log tap: %s dropped", topic)

    def _raw(self, sample: object) -> None:
        log = self._log
        if log is None:
            return
        try:
            # The frozen samples themselves: the log's writer process encodes them (telemetry.log_encode).
            if isinstance(sample, GyroSample):
                log.write_gyro_pose(sample, self._flight.state())
            elif isinstance(sample, MotorSample):
                log.write("raw/motors", sample)
            elif isinstance(sample, ArmsSample):
                log.write("raw/arms", sample)
            elif isinstance(sample, DetectorMarker):
                msg = DetectorMsg(
                    t_s=sample.t_s,
                    event=sample.kind,
                    bias_nm=sample.bias_nm,
                    level_q_wxyz=sample.level_q_wxyz,
                )
                log.write("raw/detector", msg)
            elif isinstance(sample, StrokeMarker):
                log.write("raw/stroke", StrokeMsg(t_s=sample.t_s, **sample.fields()))
        except Exception:
            self.errors += 1
            logger.exception("flight log tap dropped a sample")

    def sample(self) -> None:
        """One sampling step: streams at their rates, the events since the last step."""
        status = self._m.status(counters=False)
        t = status.t_s
        events = self._events.drain()
        if self._events.dropped != self._events_dropped:
            n, self._events_dropped = self._events.dropped - self._events_dropped, self._events.dropped
            self._emit("log", LogMsg(t_s=t, level="warning", text=f"telemetry: {n} mission events dropped"))
        for ev in events:
            if isinstance(ev, PhaseBegan):
                self._emit("log", LogMsg(t_s=t, level="info", text=f"phase {ev.name}"))
        streams = StreamsSample(
            t_s=t,
            phase=status.phase,
            vehicle=status.vehicle,
            tau_body_nm=status.tau_body_nm,
            threshold_nm=self._threshold,
            detector_armed=status.detector_armed,
            arms=status.arms,
        )
        if self._log is not None:
            self._write_log("streams", streams)  # the log's writer process makes the three messages
        if self._pub is not None or self._live is not None:
            for topic, msg in stream_messages(streams):
                self._emit(topic, msg, log=False)
        for ev in events:
            self._event(t, ev)

    def _event(self, t: float, ev: MissionEvent) -> None:
        """A mission event as its messages (the plane and the plan stamped with the sampling time)."""
        if isinstance(ev, ContactRegistered):
            c = ev.contact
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
        elif isinstance(ev, ContactRejected):
            r = ev.rejected
            self._emit(
                "contact",
                ContactMsg(t_s=r.t_s, arm=None, point_world_m=None, tau_body_nm=r.tau_nm, angle_deg=None),
            )
            self._emit("log", LogMsg(t_s=r.t_s, level="warning", text=f"contact rejected: {r.why}"))
        elif isinstance(ev, PlaneEstimated):
            p = ev.plane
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
                    incline_ci95_deg=p.incline_ci95_deg,
                    heading_ci95_deg=p.heading_ci95_deg,
                ),
            )
        elif isinstance(ev, LandingPlanned):
            lp = ev.plan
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
        status = self._m.status()
        drops = dict(self._pub.stats.dropped) if self._pub is not None else {}
        log_drops = self._log.stats.lost if self._log is not None else 0
        self._emit(
            "health",
            HealthMsg(
                t_s=status.t_s,
                links_ok={"flight": status.vehicle.healthy, "mission": status.streaming},
                drops=drops,
                log_drops=log_drops,
                gyro_dropped=status.counters["gyro_dropped"],
            ),
        )

    async def run(self) -> None:
        """Sample until cancelled (the composition root cancels it after the mission)."""
        clock = self._clock
        n = 0
        while True:
            self.sample()
            if n % 50 == 0:
                self.health()
            n += 1
            await clock.sleep(TAP_PERIOD_S)
