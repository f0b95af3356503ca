"""The contact pipeline's async shell: one task per input stream, feeding `model.pipeline.ContactPipeline`.

Motor commands and arm joints only update the observer's inputs; every gyro sample runs the model's
chain (spike filter, observer, detector, confirmer) and a detector event while armed is queued with the
joint state and pose of that same sample. The mission waits for the confirmer's verdict before it
accepts a contact. The chain itself is in the model, so the replays and the bench run the same code.
"""

from __future__ import annotations

import asyncio
from array import array
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Literal

from uamflight.config import ArmSide, MissionConfig, VehicleConfig
from uamflight.model.contact import ContactConfirmer, ContactDetector, ContactEvent
from uamflight.model.gyro_filter import RateStepFilter
from uamflight.model.latency import DelayHistogram
from uamflight.model.load import LoadEvent
from uamflight.model.observer import MomentumObserver
from uamflight.model.pipeline import ContactPipeline
from uamflight.ports import Arms, ArmsSample, Clock, Flight, VehicleState

TRACE_PERIOD_S = 0.02  # 50 Hz history for plots and telemetry; the observer itself runs at IMU rate
TRACE_MAX_ENTRIES = 90_000  # half an hour of it (a mission is 2-3 minutes; a battery lasts ~20)


@dataclass(frozen=True)
class DetectedContact:
    """A detector event with the joint state and pose of that same gyro sample (not of a later tick)."""

    event: ContactEvent
    arms: ArmsSample | None
    state: VehicleState


@dataclass(frozen=True)
class DetectedLoad:
    """A load-channel event (its joint sample's angles are in it) with the pose the channel had then (that
    of the last gyro sample: the flight log holds it beside that sample, so the replay places it the same)."""

    event: LoadEvent
    pos_ned_m: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    tau_nm: tuple[float, float, float]  # the body torque residual then


@dataclass(frozen=True)
class DetectorMarker:
    """Arming and bias calibration, for the flight log: replay re-runs the flight with them exactly."""

    t_s: float
    kind: Literal["arm", "disarm", "bias_begin", "bias_end", "level"]
    bias_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # "level": the level bias measured on the pad (surface.level_from_ground), taken out of every attitude.
    level_q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class StrokeMarker:
    """One arm's stroke as the blocked channel saw it, for the flight log: its start ("begin": the
    end-effector and the stroke direction, body frame) and each tick's input ("check")."""

    t_s: float
    kind: str  # "begin" | "check" | "end" (the arm stopped advancing: its load channel stops listening)
    side: str
    p_ee_body_m: tuple[float, float, float]
    p_ee_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dir_body: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # "check": the joints and the attitude the end-effector was placed with (a blocked contact's interval).
    q_rad: tuple[float, float, float] | None = None
    q_wxyz: tuple[float, float, float, float] | None = None

    def fields(self) -> dict[str, object]:
        return {
            "event": self.kind,
            "side": self.side,
            "p_ee_body_m": self.p_ee_body_m,
            "p_ee_world_m": self.p_ee_world_m,
            "dir_body": self.dir_body,
            "q_rad": self.q_rad,
            "q_wxyz": self.q_wxyz,
        }


class Trace:
    """Decimated history of the residual and the detector state (for the figures), the last
    `max_entries` samples in flat arrays: 33 bytes a sample, not the ~190 of lists of floats and tuples.
    A soak hovering for hours (issue #21) grew 0.6 MB a minute with the lists; here half an hour at 50 Hz
    is 3 MB at most, and then the oldest half goes."""

    def __init__(self, max_entries: int = TRACE_MAX_ENTRIES) -> None:
        self.max_entries = max_entries
        self._t = array("d")
        self._tau = array("d")  # x, y, z per sample
        self._armed = bytearray()

    def add(self, t_s: float, tau_nm: tuple[float, float, float], armed: bool) -> None:
        self._t.append(t_s)
        self._tau.extend(tau_nm)
        self._armed.append(armed)
        if len(self._t) > self.max_entries:
            half = len(self._t) // 2
            del self._t[:half], self._tau[: 3 * half], self._armed[:half]

    def __len__(self) -> int:
        return len(self._t)

    @property
    def t_s(self) -> list[float]:
        return self._t.tolist()

    @property
    def tau_nm(self) -> list[tuple[float, float, float]]:
        v = self._tau
        return [(v[i], v[i + 1], v[i + 2]) for i in range(0, len(v), 3)]

    @property
    def armed(self) -> list[bool]:
        return [bool(a) for a in self._armed]


class Pipeline:
    def __init__(
        self, flight: Flight, arms: Arms, clock: Clock, vehicle: VehicleConfig, cfg: MissionConfig
    ) -> None:
        self._flight = flight
        self._arms = arms
        self._clock = clock
        self.model = ContactPipeline(vehicle, cfg)
        self.events: asyncio.Queue[DetectedContact] = asyncio.Queue(maxsize=64)
        self.load_events: asyncio.Queue[DetectedLoad] = asyncio.Queue(maxsize=64)
        self.last_arms: ArmsSample | None = None
        self.dropped_events = 0
        self.trace = Trace()
        self._next_trace_s = 0.0
        # The gyro sample's path: its time (the autopilot's, mapped onto our clock by the backend) to its
        # observer update here, and the longest wait between two updates (issue #23's latency figures).
        self.gyro_latency = DelayHistogram()
        self.gyro_gap_max_s = 0.0
        self.gyro_gap_end_s = 0.0  # when the longest gap ended (this clock): to find what stalled
        # Observers of the raw inputs (flight log): called with each sample, must not block.
        self.taps: list[Callable[[object], None]] = []

    # The model's parts, for the mission, telemetry and tests.
    @property
    def observer(self) -> MomentumObserver:
        return self.model.observer

    @property
    def detector(self) -> ContactDetector:
        return self.model.detector

    @property
    def gyro_filter(self) -> RateStepFilter | None:
        return self.model.gyro_filter

    @property
    def confirmer(self) -> ContactConfirmer:
        return self.model.confirmer

    @property
    def tau_nm(self) -> tuple[float, float, float]:
        return self.model.tau_nm

    @property
    def gyro_samples(self) -> int:
        return self.model.samples

    def arm_detector(self, quiet_start: bool = False) -> None:
        # Events from before arming belong to a manoeuvre, not to a probe.
        while not self.events.empty():
            self.events.get_nowait()
        t = self._clock.now()
        self.model.arm(t, quiet_start)
        self.mark(DetectorMarker(t, "arm"))

    def disarm_detector(self) -> None:
        if self.model.armed:
            self.mark(DetectorMarker(self._clock.now(), "disarm"))
        self.model.disarm()  # the load channels too

    def verdict(self, event: ContactEvent) -> bool | None:
        """The confirmer's verdict on this event: None while it is judged, False if it never will be."""
        return self.model.verdict(event)

    def load_verdict(self, event: LoadEvent) -> bool | None:
        return self.model.load_verdict(event)

    def begin_stroke(
        self, side: ArmSide, p_ee_body_m: tuple[float, float, float], dir_body: tuple[float, float, float]
    ) -> None:
        """An arm's stroke starts: logged (the replay's blocked and load channels start from it), and its
        load channel learns the free-air load, then listens."""
        t = self._clock.now()
        self.mark(StrokeMarker(t, "begin", side, p_ee_body_m, dir_body=dir_body))
        self.model.arm_load(t, side, dir_body)
        while not self.load_events.empty():
            self.load_events.get_nowait()  # from an earlier stroke

    def end_stroke(self, side: ArmSide, p_ee_body_m: tuple[float, float, float]) -> None:
        """The arm stopped advancing along its stroke (its decelerating joints are not a load)."""
        self.mark(StrokeMarker(self._clock.now(), "end", side, p_ee_body_m))
        self.model.end_load(side)

    def counters(self) -> dict[str, int]:
        """For the run summary: samples seen, withheld by the spike filter, real steps, lost events, the
        gyro path latency (p50, p99, max) and the longest gap between two observer updates [us]."""
        lat = self.gyro_latency
        return {
            **self.model.counters(),
            "events_dropped": self.dropped_events,
            "gyro_latency_p50_us": round(1e6 * lat.quantile_s(0.5)),
            "gyro_latency_p99_us": round(1e6 * lat.quantile_s(0.99)),
            "gyro_latency_max_us": round(1e6 * lat.max_s),
            "gyro_gap_max_us": round(1e6 * self.gyro_gap_max_s),
            "gyro_gap_end_ms": round(1e3 * self.gyro_gap_end_s),
        }

    def mark(self, marker: object) -> None:
        """Hand a mission record to the taps (the flight log), e.g. what the blocked channel saw."""
        for tap in self.taps:
            tap(marker)

    async def calibrate_bias(
        self, window_s: float, wait: Callable[[float], Awaitable[None]]
    ) -> tuple[float, float, float]:
        """Average the residual over `window_s` in the current (held) pose and subtract it from now on.

        `wait` is the mission's live wait (it keeps the setpoint heartbeat going meanwhile).
        """
        self.model.begin_bias()
        self.mark(DetectorMarker(self._clock.now(), "bias_begin"))
        await wait(window_s)
        bias = self.model.end_bias()
        self.mark(DetectorMarker(self._clock.now(), "bias_end", bias))
        return bias

    async def run_gyro(self) -> None:
        model = self.model
        on_gyro, taps, trace, events = model.on_gyro, self.taps, self.trace, self.events
        det = model.detector
        state = self._flight.state
        now, latency = self._clock.now, self.gyro_latency
        last = None
        async for s in self._flight.gyro():
            t = s.t_s
            t_now = now()
            latency.add(t_now - t)
            if last is not None and t_now - last > self.gyro_gap_max_s:
                self.gyro_gap_max_s = t_now - last
                self.gyro_gap_end_s = t_now
            last = t_now
            kept, tau, ev, _ = on_gyro(t, s.wx_rad_s, s.wy_rad_s, s.wz_rad_s)
            for tap in taps:
                tap(s)  # the log writes this sample with state(), the pose set below
            if model.load_armed:
                st = state()
                model.set_pose(st.t_s, st.pos_ned_m, st.vel_ned_m_s, st.q_wxyz)
            if not kept:
                continue
            if ev is not None:
                if events.full():
                    self.dropped_events += 1
                else:
                    events.put_nowait(DetectedContact(ev, self.last_arms, self._flight.state()))
            if t >= self._next_trace_s:
                self._next_trace_s = t + TRACE_PERIOD_S
                trace.add(t, tau, det.armed)

    async def run_motors(self) -> None:
        set_motors = self.model.set_motors
        async for m in self._flight.motors():
            set_motors(m.t_s, m.u)
            for tap in self.taps:
                tap(m)

    async def run_arms(self) -> None:
        model = self.model
        set_arms, on_currents, events = model.set_arms, model.on_currents, self.load_events
        state = self._flight.state
        async for a in self._arms.samples():
            for tap in self.taps:
                tap(a)  # every sample is logged: the replay decimates it again as here
            r, le = a.right, a.left
            if set_arms(a.t_s, r.q_rad, r.qdot_rad_s, le.q_rad, le.qdot_rad_s):
                self.last_arms = a
                if model.load_armed:
                    if model.gyro_silent(a.t_s):
                        # The gyro stream is gone (a gyro fault; the autopilot flies on): the pose comes
                        # with the gyro samples, so without them a load contact would be placed, and the
                        # arms' weight turned, with the last one. NOT in the log: the exact replay of such
                        # a flight places its load contacts with the logged poses (docs/sensing.md).
                        st = state()
                        model.set_pose(st.t_s, st.pos_ned_m, st.vel_ned_m_s, st.q_wxyz)
                    ev, _ = on_currents(a.t_s, r.q_rad, r.current_a, le.q_rad, le.current_a)
                    if ev is not None and model.pose is not None:
                        if events.full():
                            self.dropped_events += 1
                        else:
                            events.put_nowait(DetectedLoad(ev, model.pose[0], model.pose[1], model.tau_nm))
