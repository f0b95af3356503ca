"""Contact detection on the observer residual, its confirmation, and which arm touched (the paper's
virtual-moment test).

The detector only listens while armed (probing): the residual also rises in manoeuvres and transients,
so outside probing a crossing is not a contact (paper; notes A5). After a contact it stays deaf for the
refractory time and until the residual has dropped below the release level, so one touch that keeps
pressing, or bounces, gives one event. The confirmer then tells a touch (the residual stays while the
arm presses on) from an impulse (it decays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from uamflight.model.arm import forward_kinematics, jacobian
from uamflight.model.frames import FloatArray

if TYPE_CHECKING:
    from collections.abc import Mapping

    from uamflight.config.mission import DetectorConfig, LocalizationConfig
    from uamflight.config.probing import ProbingConfig
    from uamflight.config.vehicle import ArmSide, VehicleConfig

Vec3f = tuple[float, float, float]
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_AXIS_NAMES: tuple[Literal["x"], Literal["y"], Literal["z"]] = ("x", "y", "z")


@dataclass(frozen=True)
class ContactEvent:
    """A registered contact: `t_s` when it was confirmed, `onset_t_s` the first sample above threshold."""

    t_s: float
    onset_t_s: float
    tau_nm: Vec3f
    axis: Literal["x", "y", "z", "norm"]


class ResidualEwma:
    """First-order low-pass of the residual before the detector (the seed's EWMA, `DetectorConfig.ewma_*`).

    Exact for any sample spacing: r += (1 - e^(-dt/T)) (tau - r); the first sample starts it. A gap
    longer than the observer's own re-reference gap restarts it too (the residual restarted there).
    """

    __slots__ = ("_max_gap", "_t", "_tc", "x", "y", "z")

    def __init__(self, time_constant_s: float, max_gap_s: float) -> None:
        self._tc = time_constant_s
        self._max_gap = max_gap_s
        self._t = -math.inf
        self.x = self.y = self.z = 0.0

    def update(self, t_s: float, tau: Vec3f) -> Vec3f:
        dt = t_s - self._t
        self._t = t_s
        if dt > self._max_gap or dt < 0.0:
            self.x, self.y, self.z = tau
        elif not (math.isfinite(tau[0]) and math.isfinite(tau[1]) and math.isfinite(tau[2])):
            return tau  # the detector skips it; the filter must not keep it forever
        else:
            a = 1.0 - math.exp(-dt / self._tc)
            self.x += a * (tau[0] - self.x)
            self.y += a * (tau[1] - self.y)
            self.z += a * (tau[2] - self.z)
        return (self.x, self.y, self.z)


class ContactDetector:
    """Threshold with hysteresis, minimum duration and refractory time on the configured axes."""

    __slots__ = (
        "_above", "_armed", "_axes", "_deaf_until", "_latched", "_min_dur", "_norm", "_onset", "_quiet_start",
        "_refractory", "_release", "_threshold",
    )  # fmt: skip

    def __init__(self, cfg: DetectorConfig) -> None:
        self._axes = tuple(_AXIS_INDEX[a] for a in cfg.axes)
        self._norm = cfg.mode == "norm"
        self._threshold = cfg.threshold_nm
        self._release = cfg.threshold_nm - cfg.hysteresis_nm
        self._min_dur = cfg.min_duration_s
        self._refractory = cfg.refractory_s
        self._armed = False
        self._deaf_until = -math.inf
        self._above = False
        self._latched = False
        self._onset = 0.0
        self._quiet_start = False

    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, t_s: float, quiet_start: bool = False) -> None:
        """Listen from t_s on (earlier samples are ignored). `quiet_start` (a stroke's start): a residual
        already above the threshold on the first sample is not this stroke's contact, it rose before the
        arm moved (the other arm resting on a steep roof, a manoeuvre's transient): wait for its release."""
        self._armed = True
        self._deaf_until = t_s
        self._above = False
        self._latched = False
        self._quiet_start = quiet_start

    def disarm(self) -> None:
        self._armed = False
        self._above = False
        self._latched = False

    def update(self, t_s: float, tau: Vec3f) -> ContactEvent | None:
        """One residual sample [N m]; returns the event on the sample that confirms a contact."""
        if not self._armed or t_s < self._deaf_until:
            return None
        if self._norm:
            s = 0.0
            for i in self._axes:
                s += tau[i] * tau[i]
            level = math.sqrt(s)
            axis_i = -1
        else:
            level = -1.0
            axis_i = 0
            for i in self._axes:
                v = abs(tau[i])
                if v > level:
                    level, axis_i = v, i
        if not math.isfinite(level):
            return None
        if self._quiet_start:
            self._quiet_start = False
            if level > self._threshold:
                self._latched = True
                return None
        if self._latched:
            # After a contact: wait for the release level before a new onset can count.
            if level < self._release:
                self._latched = False
            return None
        if self._above:
            if level < self._release:
                self._above = False
                return None
        elif level > self._threshold:
            self._above = True
            self._onset = t_s
        else:
            return None
        if t_s - self._onset < self._min_dur:
            return None
        self._above = False
        self._latched = True
        self._deaf_until = t_s + self._refractory
        axis: Literal["x", "y", "z", "norm"] = "norm" if axis_i < 0 else _AXIS_NAMES[axis_i]
        return ContactEvent(t_s=t_s, onset_t_s=self._onset, tau_nm=(tau[0], tau[1], tau[2]), axis=axis)


class ContactConfirmer:
    """Persistence test of one detected contact, fed the residual samples after its event.

    While the window runs the mission keeps the arm pressing along its stroke. The roof pushes back on a
    pressing end-effector, so a real contact's residual stays (it grows as the arm pushes the vehicle
    away); a torque impulse in free air decays with the observer's time constant 1/K once it ends. The
    residual about the event's axis, with the event's sign (the norm in norm mode), is averaged over the
    last quarter of the window (a mean: single noisy samples do not decide). At the window's end the
    verdict is True when that mean is at least `level_nm` and at least `peak_ratio` times the highest
    residual seen since the event (an impulse large enough to stay above the level has still decayed
    far from its peak). `window_s` = 0 confirms every event at once (no confirmation).
    """

    __slots__ = (
        "_axes", "_axis", "_level", "_n", "_ratio", "_sign", "_sum", "_t_end", "_t_tail", "_window",
        "decided_t_s", "event", "peak_nm", "pending", "tail_mean_nm", "verdict",
    )  # fmt: skip

    def __init__(
        self, window_s: float, level_nm: float, peak_ratio: float = 0.0, axes: tuple[int, ...] = (0, 1, 2)
    ) -> None:
        self._window = window_s
        self._level = level_nm
        self._ratio = peak_ratio
        self._axes = axes
        self._axis = 0
        self._sign = 1.0
        self._t_end = self._t_tail = 0.0
        self._sum = 0.0
        self._n = 0
        self.event: ContactEvent | None = None  # the event being (or last) judged
        self.verdict: bool | None = None
        self.decided_t_s: float | None = None
        self.peak_nm = 0.0  # the highest (sign-aligned) residual since the event [N m]
        self.tail_mean_nm = math.nan  # its mean over the window's last quarter, once decided [N m]
        self.pending = False  # an event waits for its verdict (an attribute: read on every gyro sample)

    @classmethod
    def from_config(cls, probing: ProbingConfig, det: DetectorConfig) -> ContactConfirmer:
        level = probing.confirm_fraction * det.threshold_nm
        axes = tuple(_AXIS_INDEX[a] for a in det.axes)
        return cls(probing.confirm_s, level, probing.confirm_peak_ratio, axes)

    def _aligned(self, tau: Vec3f) -> float:
        if self._axis >= 0:
            return self._sign * tau[self._axis]
        return math.sqrt(sum(tau[i] * tau[i] for i in self._axes))

    def start(self, ev: ContactEvent) -> None:
        self.event = ev
        self.tail_mean_nm = math.nan
        if self._window <= 0.0:
            self.verdict, self.decided_t_s, self.pending = True, ev.t_s, False
            return
        self.verdict = self.decided_t_s = None
        self.pending = True
        self._axis = -1 if ev.axis == "norm" else _AXIS_INDEX[ev.axis]
        self._sign = 1.0 if self._axis < 0 or ev.tau_nm[self._axis] >= 0.0 else -1.0
        self._t_end = ev.t_s + self._window
        self._t_tail = ev.t_s + 0.75 * self._window
        self._sum, self._n = 0.0, 0
        self.peak_nm = self._aligned(ev.tau_nm)

    def cancel(self) -> None:
        """The mission stopped listening (disarmed, re-armed): the pending event gets no verdict."""
        if self.pending:
            self.event = None
            self.pending = False

    def update(self, t_s: float, tau: Vec3f) -> None:
        """One residual sample [N m] after the event (call only while `pending`)."""
        v = self._aligned(tau)
        if not math.isfinite(v):
            return
        self.peak_nm = max(self.peak_nm, v)
        if t_s >= self._t_tail:
            self._sum += v
            self._n += 1
        if t_s >= self._t_end:
            mean = self._sum / self._n
            self.tail_mean_nm = mean
            self.verdict = mean >= self._level and mean >= self._ratio * self.peak_nm
            self.decided_t_s, self.pending = t_s, False


@dataclass(frozen=True)
class Localization:
    """Which arm touched (None: no arm's virtual moment within the gate), the angles, the winner's point."""

    side: ArmSide | None
    angle_deg: dict[ArmSide, float] = field(default_factory=dict)
    p_e_body_m: Vec3f | None = None
    f_virtual_body: dict[ArmSide, Vec3f] = field(default_factory=dict)


def _unit(v: FloatArray) -> FloatArray | None:
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n < 1e-12:
        return None
    return np.asarray(v / n)


def _angle_deg(a: FloatArray, b: FloatArray) -> float:
    ua, ub = _unit(a), _unit(b)
    if ua is None or ub is None:
        return math.nan
    return math.degrees(math.acos(max(-1.0, min(1.0, float(ua @ ub)))))


def localize(
    tau_nm: Vec3f,
    arms: Mapping[ArmSide, tuple[Vec3f, Vec3f]],
    vehicle: VehicleConfig,
    probing_dir_body: Mapping[ArmSide, Vec3f],
    cfg: LocalizationConfig,
) -> Localization:
    """Match the observed 3-axis torque against each arm's virtual moment p_e x f_v.

    A contact force f at p gives the external torque p x f; the roof pushes back against the motion, so
    f_v = -J qdot / |J qdot|, or minus the probing direction when the end-effector is (nearly) still.
    Pass the full 3-axis tau_hat even when the detector watches one axis. `p_e` is taken from the body
    origin (the arm pivot), as in the paper; the CoM shift of the arms is a few millimetres.
    """
    tau = np.asarray(tau_nm, dtype=float)
    angles: dict[ArmSide, float] = {}
    points: dict[ArmSide, Vec3f] = {}
    forces: dict[ArmSide, Vec3f] = {}
    for side, (q, qdot) in arms.items():
        arm = vehicle.arms[side]
        p_e = forward_kinematics(q, arm)
        v_e = jacobian(q, arm) @ np.asarray(qdot, dtype=float)
        speed = float(np.linalg.norm(v_e))
        f_v = _unit(-v_e) if speed >= cfg.still_speed_m_s else None
        if f_v is None:
            f_v = _unit(-np.asarray(probing_dir_body[side], dtype=float))
        if f_v is None:
            continue
        ang = _angle_deg(np.cross(p_e, f_v), tau)
        if math.isnan(ang):
            continue
        angles[side] = ang
        points[side] = (float(p_e[0]), float(p_e[1]), float(p_e[2]))
        forces[side] = (float(f_v[0]), float(f_v[1]), float(f_v[2]))
    if not angles:
        return Localization(side=None, angle_deg=angles, f_virtual_body=forces)
    best = min(angles, key=lambda s: angles[s])
    if angles[best] >= cfg.angle_gate_deg:
        return Localization(side=None, angle_deg=angles, f_virtual_body=forces)
    return Localization(side=best, angle_deg=angles, p_e_body_m=points[best], f_virtual_body=forces)


def contact_point_world(
    pos_ned_m: FloatArray | Vec3f, R_wb: FloatArray, p_e_body_m: FloatArray | Vec3f
) -> FloatArray:
    """p_c = p_b + R_b p_e: the end-effector contact point in the world, NED [m]."""
    return np.asarray(
        np.asarray(pos_ned_m, dtype=float) + np.asarray(R_wb, dtype=float) @ np.asarray(p_e_body_m)
    )
