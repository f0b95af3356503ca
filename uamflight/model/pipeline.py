"""The one per-sample contact chain: rate-step filter -> momentum observer [-> EWMA] -> detector -> confirmer.

The flight's async shell (`uamflight.mission.pipeline`), the exact replay of a flight log and the observer
bench all drive this object, so what they compute is the same by construction. No clock: every call
carries the time of its sample. Scalar Python on the hot path (`on_gyro` runs at the IMU rate).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from uamflight.model.contact import ContactConfirmer, ContactDetector, ContactEvent, ResidualEwma
from uamflight.model.gyro_filter import RateStepFilter
from uamflight.model.observer import MomentumObserver

if TYPE_CHECKING:
    from uamflight.config.mission import MissionConfig, ProbingConfig
    from uamflight.config.vehicle import ArmSide, VehicleConfig

Vec3f = tuple[float, float, float]
# What one gyro sample did: (kept by the spike filter, residual tau [N m], the detector's event or None,
# the confirmer's verdict given on this very sample or None). A plain tuple: a NamedTuple costs 0.6 us
# per sample to build, a fifth of the whole chain.
GyroStep = tuple[bool, Vec3f, ContactEvent | None, bool | None]


def probe_direction(cfg: ProbingConfig, side: ArmSide) -> Vec3f:
    """Unit probing direction for one arm: the configured one, mirrored in y for the left arm (if set)."""
    dx, dy, dz = cfg.direction_body
    if side == "left" and cfg.mirror_left:
        dy = -dy
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    return (dx / n, dy / n, dz / n)


class ContactPipeline:
    """Feed the inputs as they arrive; `on_gyro` per gyro sample returns what it did (a `GyroStep`).

    Motor commands and arm joints only update the observer's inputs. A gyro sample the spike filter drops
    reaches nothing else (the residual stays the previous one). A detector event while armed starts the
    confirmer on it; the confirmer judges it on the residual samples that follow.
    """

    __slots__ = (
        "_accept", "_detect", "_joint_period_s", "_next_joint_s", "_observe", "confirmer", "detector",
        "ewma", "gyro_filter", "observer", "samples", "tau_nm",
    )  # fmt: skip

    def __init__(self, vehicle: VehicleConfig, cfg: MissionConfig) -> None:
        self.observer = MomentumObserver.from_config(vehicle, cfg.observer)
        self.detector = ContactDetector(cfg.detector)
        self.gyro_filter = RateStepFilter.from_config(cfg.gyro_filter, cfg.observer.max_gap_s)
        self.confirmer = ContactConfirmer.from_config(cfg.probing, cfg.detector)
        self.tau_nm: Vec3f = (0.0, 0.0, 0.0)  # the latest residual (through the EWMA when it is on)
        self.samples = 0  # gyro samples seen (dropped ones included)
        # Bound once: on_gyro runs at the IMU rate, each attribute hop costs there.
        self._accept = None if self.gyro_filter is None else self.gyro_filter.accept
        self._observe = self.observer.update
        self._detect = self.detector.update
        tc = cfg.detector.ewma_time_constant_s
        self.ewma = None if tc <= 0.0 else ResidualEwma(tc, cfg.observer.max_gap_s)
        if self.ewma is not None:
            # Composed once here, so with the filter off the hot path is exactly what it was.
            observe, smooth = self._observe, self.ewma.update

            def observe_smoothed(t_s: float, wx: float, wy: float, wz: float) -> Vec3f:
                return smooth(t_s, observe(t_s, wx, wy, wz))

            self._observe = observe_smoothed
        rate = cfg.localization.joint_state_rate_hz
        self._joint_period_s = 0.0 if rate is None else 1.0 / rate
        self._next_joint_s = -math.inf

    def take_joints(self, t_s: float) -> bool:
        """Whether a joint sample of time t_s is used (`localization.joint_state_rate_hz`): the first one
        at or after each period mark, as a fixed-rate publisher of the latest state would pass it on."""
        period = self._joint_period_s
        if period <= 0.0:
            return True
        if t_s < self._next_joint_s:
            return False
        nxt = self._next_joint_s + period
        # On the period grid of the first sample; after a gap (or the first sample), from this one.
        self._next_joint_s = nxt if t_s < nxt else t_s + period
        return True

    # --- inputs ------------------------------------------------------------------------------------
    def set_motors(self, t_s: float, u: tuple[float, ...]) -> None:
        self.observer.set_motors(t_s, u)

    def set_arms(
        self, t_s: float, q_right: Vec3f, qdot_right: Vec3f, q_left: Vec3f, qdot_left: Vec3f
    ) -> bool:
        """One joint sample; False when the joint-state rate drops it (the caller keeps its previous one)."""
        if not self.take_joints(t_s):
            return False
        self.observer.set_arms(t_s, q_right, qdot_right, q_left, qdot_left)
        return True

    def on_gyro(self, t_s: float, wx: float, wy: float, wz: float) -> GyroStep:
        self.samples += 1
        accept = self._accept
        if accept is not None and not accept(t_s, wx, wy, wz):
            return (False, self.tau_nm, None, None)  # a spike: nothing new downstream
        tau = self.tau_nm = self._observe(t_s, wx, wy, wz)
        ev = self._detect(t_s, tau)
        conf = self.confirmer
        verdict: bool | None = None
        if conf.pending:
            conf.update(t_s, tau)
            if not conf.pending:
                verdict = conf.verdict
        if ev is not None:
            conf.start(ev)
            if not conf.pending:
                verdict = conf.verdict  # no confirmation window: decided at once
        return (True, tau, ev, verdict)

    # --- the mission's markers ---------------------------------------------------------------------
    def arm(self, t_s: float) -> None:
        """Listen for contacts from t_s on; a verdict still pending is never given."""
        self.detector.arm(t_s)
        self.confirmer.cancel()

    def disarm(self) -> None:
        self.detector.disarm()
        self.confirmer.cancel()

    def begin_bias(self) -> None:
        self.observer.begin_bias()

    def end_bias(self) -> Vec3f:
        return self.observer.end_bias()

    # --- queries -----------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self.detector.armed

    def verdict(self, event: ContactEvent) -> bool | None:
        """The confirmer's verdict on this event: None while it is judged, False if it never will be."""
        c = self.confirmer
        if c.event is not event:
            return False
        return c.verdict

    def counters(self) -> dict[str, int]:
        """Samples seen, withheld by the spike filter, real steps taken as the new reference."""
        f = self.gyro_filter
        return {
            "gyro_samples": self.samples,
            "gyro_dropped": 0 if f is None else f.dropped,
            "gyro_rereferenced": 0 if f is None else f.rereferenced,
        }
