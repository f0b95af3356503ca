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
from uamflight.model.load import GRAVITY_M_S2, LoadChannel, LoadEvent, gravity_body, to_body
from uamflight.model.load_confirm import LoadConfirmer
from uamflight.model.observer import MomentumObserver

if TYPE_CHECKING:
    from uamflight.config.mission import MissionConfig
    from uamflight.config.probing import ProbingConfig
    from uamflight.config.vehicle import ArmSide, VehicleConfig

Vec3f = tuple[float, float, float]
Quat = tuple[float, float, float, float]
# What one arms sample did to the load channel: (the event it detected or None, the load confirmer's
# verdict given on this very sample or None).
LoadStep = tuple[LoadEvent | None, bool | None]
_NO_LOAD: LoadStep = (None, None)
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


class _Derivative:
    """The low-passed derivative of a sampled 3-vector (time constant `tc_s`); 0 after a gap longer than
    `max_gap_s` or a reset, the last value again for a sample of the same time (an estimate read between
    its updates)."""

    __slots__ = ("_last", "_max_gap", "_tc", "value")

    def __init__(self, tc_s: float, max_gap_s: float) -> None:
        self._tc, self._max_gap = tc_s, max_gap_s
        self._last: tuple[float, Vec3f] | None = None
        self.value: Vec3f = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self._last, self.value = None, (0.0, 0.0, 0.0)

    def step(self, t_s: float, v: Vec3f) -> Vec3f:
        last, self._last = self._last, (t_s, v)
        if last is None:
            self.value = (0.0, 0.0, 0.0)
            return self.value
        dt = t_s - last[0]
        if dt <= 0.0:
            return self.value
        if dt > self._max_gap:
            self.value = (0.0, 0.0, 0.0)
            return self.value
        k = 1.0 - math.exp(-dt / self._tc)
        u, p = last[1], self.value
        self.value = (
            p[0] + k * ((v[0] - u[0]) / dt - p[0]),
            p[1] + k * ((v[1] - u[1]) / dt - p[1]),
            p[2] + k * ((v[2] - u[2]) / dt - p[2]),
        )
        return self.value


class ContactPipeline:
    """Feed the inputs as they arrive; `on_gyro` per gyro sample returns what it did (a `GyroStep`).

    Motor commands and arm joints only update the observer's inputs. A gyro sample the spike filter drops
    reaches nothing else (the residual stays the previous one). A detector event while armed starts the
    confirmer on it; the confirmer judges it on the residual samples that follow.
    """

    __slots__ = (
        "_accel", "_accept", "_alpha", "_detect", "_joint_period_s", "_last_gyro_t", "_load_dirs",
        "_load_t0", "_max_gap", "_next_joint_s", "_observe", "alpha_body", "confirmer", "detector", "ewma",
        "g_body", "gyro_filter", "inertia", "load", "load_armed", "load_confirmer", "observer", "pose",
        "samples", "tau_nm",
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
        # The servo-load channel (model.load), one per arm, listening only during an arm's stroke.
        lc = cfg.load_detector
        self.load: dict[ArmSide, LoadChannel] | None = (
            {s: LoadChannel(s, vehicle.arms[s], lc) for s in ("right", "left")} if lc.enabled else None
        )
        self.load_confirmer = LoadConfirmer(lc)
        self.load_armed = False  # some arm's load channel listens: the shell then feeds `set_pose`
        self._load_dirs: dict[ArmSide, Vec3f] = {}
        self.g_body: Vec3f = (0.0, 0.0, GRAVITY_M_S2)
        # The vehicle's (position, attitude) of the last gyro sample: where a load contact is placed.
        self.pose: tuple[Vec3f, Quat] | None = None
        self._last_gyro_t = -math.inf
        self._load_t0 = math.inf  # when the load channel was last armed (a stroke's start)
        self._max_gap = cfg.observer.max_gap_s
        # The vehicle's own motion for the arms' load model (load_detector.inertia): the body's angular
        # acceleration from the gyro, its linear one from the estimate's velocity, each differentiated and
        # low-passed; (t, value) of the last sample of each.
        self.inertia = lc.inertia
        self._alpha = _Derivative(lc.accel_time_constant_s, self._max_gap)  # of the gyro
        self._accel = _Derivative(lc.accel_time_constant_s, self._max_gap)  # of the velocity, world NED
        self.alpha_body: Vec3f = (0.0, 0.0, 0.0)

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
        self._last_gyro_t = t_s
        if self.load_armed and self.inertia != "off":
            self.alpha_body = self._alpha.step(t_s, (wx, wy, wz))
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

    def set_pose(self, t_s: float, pos_ned_m: Vec3f, vel_ned_m_s: Vec3f, q_wxyz: Quat) -> None:
        """The vehicle's estimate (its own time t_s) with a gyro sample, while a load channel listens: the
        field the arms' weight feels in the body (gravity, less the vehicle's acceleration with
        `inertia: full`), and the pose a load contact is placed with."""
        g = gravity_body(q_wxyz)
        if self.inertia == "full":
            a = to_body(q_wxyz, self._accel.step(t_s, vel_ned_m_s))
            g = (g[0] - a[0], g[1] - a[1], g[2] - a[2])
        self.g_body = g
        self.pose = (pos_ned_m, q_wxyz)

    def gyro_silent(self, t_s: float) -> bool:
        """No gyro sample for longer than the observer's gap: the load channel's pose must come from
        elsewhere (`set_pose` with each bus sample), and the vehicle's angular acceleration is unknown."""
        return t_s - self._last_gyro_t > self._max_gap

    def on_currents(
        self, t_s: float, q_right: Vec3f, i_right: Vec3f, q_left: Vec3f, i_left: Vec3f
    ) -> LoadStep:
        """One joint sample's angles and currents [rad, A] (one that `set_arms` took) for the load channel."""
        if not self.load_armed or self.load is None:
            return _NO_LOAD
        conf = self.load_confirmer
        ev: LoadEvent | None = None
        verdict: bool | None = None
        if self.gyro_silent(t_s):
            self.alpha_body = (0.0, 0.0, 0.0)  # the last gyro's, stale
        sides: tuple[tuple[ArmSide, Vec3f, Vec3f], ...] = (
            ("right", q_right, i_right),
            ("left", q_left, i_left),
        )
        for side, q, i in sides:
            ch = self.load[side]
            if not ch.armed:
                continue
            got = ch.update(t_s, q, i, self.g_body, self.alpha_body)
            if conf.pending and conf.event is not None and conf.event.side == side:
                live = not self.gyro_silent(t_s)
                conf.update(t_s, ch.force_n, self.tau_nm, live, gyro_lost=self._last_gyro_t >= self._load_t0)
                if not conf.pending:
                    verdict = conf.verdict
            elif got is not None and not conf.pending and not conf.holds(t_s):
                conf.start(got, self._load_dirs[side])
                ev = got
                if not conf.pending:
                    verdict = conf.verdict  # no confirmation window: decided at once
        return (ev, verdict)

    # --- the mission's markers ---------------------------------------------------------------------
    def arm(self, t_s: float, quiet_start: bool = False) -> None:
        """Listen for contacts from t_s on; a verdict still pending is never given. `quiet_start`: at a
        stroke's start (`ContactDetector.arm`)."""
        self.detector.arm(t_s, quiet_start)
        self.confirmer.cancel()

    def disarm(self) -> None:
        self.detector.disarm()
        self.confirmer.cancel()
        if self.load is not None:
            for side in self.load:
                self.end_load(side)

    def arm_load(self, t_s: float, side: ArmSide, d_body: Vec3f) -> None:
        """`side` starts a stroke along `d_body` at t_s: its load channel learns its free-air load, then
        listens (nothing when the channel is off)."""
        if self.load is None:
            return
        self.load[side].arm(t_s, d_body)
        self.load_confirmer.release()
        self._load_dirs[side] = d_body
        if not self.load_armed:  # the derivatives start afresh: their last samples may be a stroke old
            self._load_t0 = t_s
            self._alpha.reset()
            self._accel.reset()
            self.alpha_body = (0.0, 0.0, 0.0)
        self.load_armed = True

    def end_load(self, side: ArmSide) -> None:
        """`side` stopped advancing (its stroke's end, or the stroke is over): its channel stops listening
        and an event of it still pending gets no verdict."""
        if self.load is None:
            return
        self.load[side].disarm()
        conf = self.load_confirmer
        if conf.event is not None and conf.event.side == side:
            conf.cancel()
        self.load_armed = any(ch.armed for ch in self.load.values())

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

    def load_verdict(self, event: LoadEvent) -> bool | None:
        """The load confirmer's verdict on this event: None while it is judged, False if it never will be."""
        c = self.load_confirmer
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
