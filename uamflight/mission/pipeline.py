"""The observer -> detector pipeline as tasks: one owner per input stream.

Motor commands and arm joints only update the observer's inputs; every gyro sample passes the rate-step
filter (one-sample spikes are dropped), then runs the observer and the detector (scalar hot path) and
queues a contact event when the detector fires while armed. The confirmer judges each event on the
residual samples that follow it; the mission waits for its verdict before it accepts a contact.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Literal

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.model.contact import ContactConfirmer, ContactDetector, ContactEvent
from uamflight.model.gyro_filter import RateStepFilter
from uamflight.model.observer import MomentumObserver
from uamflight.ports import Arms, ArmsSample, Clock, Flight, VehicleState

TRACE_PERIOD_S = 0.02  # 50 Hz history for plots and telemetry; the observer itself runs at IMU rate


@dataclass(frozen=True)
class DetectedContact:
    """A detector event with the joint state and pose of that same gyro sample (not of a later tick)."""

    event: ContactEvent
    arms: ArmsSample | None
    state: VehicleState


@dataclass(frozen=True)
class DetectorMarker:
    """Arming and bias calibration, for the flight log: replay re-runs the flight with them exactly."""

    t_s: float
    kind: Literal["arm", "disarm", "bias_begin", "bias_end"]
    bias_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Trace:
    """Decimated history of the residual and the detector state (for figures and telemetry)."""

    t_s: list[float] = field(default_factory=list)
    tau_nm: list[tuple[float, float, float]] = field(default_factory=list)
    armed: list[bool] = field(default_factory=list)


class Pipeline:
    def __init__(
        self, flight: Flight, arms: Arms, clock: Clock, vehicle: VehicleConfig, cfg: MissionConfig
    ) -> None:
        self._flight = flight
        self._arms = arms
        self._clock = clock
        self.observer = MomentumObserver.from_config(vehicle, cfg.observer)
        self.detector = ContactDetector(cfg.detector)
        self.gyro_filter = RateStepFilter.from_config(cfg.gyro_filter, cfg.observer.max_gap_s)
        self.confirmer = ContactConfirmer.from_config(cfg.probing, cfg.detector)
        self.events: asyncio.Queue[DetectedContact] = asyncio.Queue(maxsize=64)
        self.tau_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.last_arms: ArmsSample | None = None
        self.gyro_samples = 0
        self.dropped_events = 0
        self.trace = Trace()
        self._next_trace_s = 0.0
        # Observers of the raw inputs (flight log): called with each sample, must not block.
        self.taps: list[Callable[[object], None]] = []

    def arm_detector(self) -> None:
        # Events from before arming belong to a manoeuvre, not to a probe.
        while not self.events.empty():
            self.events.get_nowait()
        t = self._clock.now()
        self.detector.arm(t)
        self.confirmer.cancel()
        self._mark(DetectorMarker(t, "arm"))

    def disarm_detector(self) -> None:
        if self.detector.armed:
            self._mark(DetectorMarker(self._clock.now(), "disarm"))
        self.detector.disarm()
        self.confirmer.cancel()

    def verdict(self, event: ContactEvent) -> bool | None:
        """The confirmer's verdict on this event: None while it is judged, False if it never will be."""
        c = self.confirmer
        if c.event is not event:
            return False
        return c.verdict

    def counters(self) -> dict[str, int]:
        """For the run summary: samples seen, withheld by the spike filter, real steps, lost events."""
        f = self.gyro_filter
        return {
            "gyro_samples": self.gyro_samples,
            "gyro_dropped": 0 if f is None else f.dropped,
            "gyro_rereferenced": 0 if f is None else f.rereferenced,
            "events_dropped": self.dropped_events,
        }

    def _mark(self, marker: DetectorMarker) -> None:
        for tap in self.taps:
            tap(marker)

    async def calibrate_bias(
        self, window_s: float, wait: Callable[[float], Awaitable[None]]
    ) -> tuple[float, float, float]:
        """Average the residual over `window_s` in the current (held) pose and subtract it from now on.

        `wait` is the mission's live wait (it keeps the setpoint heartbeat going meanwhile).
        """
        self.observer.begin_bias()
        self._mark(DetectorMarker(self._clock.now(), "bias_begin"))
        await wait(window_s)
        bias = self.observer.end_bias()
        self._mark(DetectorMarker(self._clock.now(), "bias_end", bias))
        return bias

    async def run_gyro(self) -> None:
        obs, det, flt, conf = self.observer, self.detector, self.gyro_filter, self.confirmer
        async for s in self._flight.gyro():
            t, wx, wy, wz = s.t_s, s.wx_rad_s, s.wy_rad_s, s.wz_rad_s
            keep = flt is None or flt.accept(t, wx, wy, wz)
            if keep:
                tau = obs.update(t, wx, wy, wz)
            for tap in self.taps:
                tap(s)
            self.gyro_samples += 1
            if not keep:
                continue  # a spike: nothing new for the observer, the detector or the confirmer
            self.tau_nm = tau
            ev = det.update(t, tau)
            if conf.pending:
                conf.update(t, tau)
            if ev is not None:
                conf.start(ev)
                if self.events.full():
                    self.dropped_events += 1
                else:
                    self.events.put_nowait(DetectedContact(ev, self.last_arms, self._flight.state()))
            if t >= self._next_trace_s:
                self._next_trace_s = t + TRACE_PERIOD_S
                self.trace.t_s.append(t)
                self.trace.tau_nm.append(tau)
                self.trace.armed.append(det.armed)

    async def run_motors(self) -> None:
        obs = self.observer
        async for m in self._flight.motors():
            obs.set_motors(m.t_s, m.u)
            for tap in self.taps:
                tap(m)

    async def run_arms(self) -> None:
        obs = self.observer
        async for a in self._arms.samples():
            self.last_arms = a
            for tap in self.taps:
                tap(a)
            obs.set_arms(a.t_s, a.right.q_rad, a.right.qdot_rad_s, a.left.q_rad, a.left.qdot_rad_s)
