"""The servo-load contact channel: the force the probing end-effector meets, from its servos' currents.

In quasi-static motion the three motor torques of an arm balance its links' weight (and what the
vehicle's angular acceleration asks of their inertia) and the contact force f at the end-effector:

    tau_motor + Q(q, g, alpha) - b = -J_e(q)^T f,

with Q the generalized force of that field on the joints (link masses at their midpoints, as the
observer takes them) and b what the model gets wrong (idle current, masses, friction), learned in free
air at the stroke's start and tracked slowly while quiet. A stroke moves the end-effector along d; the
force pushing back along it, F (f = -F d), is the least-squares solution with each joint weighed by its
current's noise (`ArmLoadModel.terms`): one number per bus sample, in newtons. For this arm it is mostly
the pivot's torque over the end-effector's lever: the moment about the body x axis that the observer
sees as roll torque, read at the joint before the vehicle has turned. A contact is F above a threshold
for a few samples in a row; its confirmation (`LoadConfirmer`) wants it to stay, and the body torque
residual to point along the moment p_e x f that force gives.

Why a second channel: the body-torque residual of the observer only grows as the hovering vehicle is
pushed (the vehicle is soft, about 2-3 N/s at 0.05 m/s), and its threshold must sit above the hover
noise of a whole vehicle; the arm's own joints see the force directly. The paper found current feedback
hard to use for impacts on a floating body; here it is used for the slow press of a stroke, cross-checked
by the body torque, and either channel works alone. Scalar Python: it runs at the bus rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uamflight.config.load_detector import LoadDetectorConfig
    from uamflight.config.vehicle import ArmConfig, ArmSide

Vec3f = tuple[float, float, float]
GRAVITY_M_S2 = 9.80665
_SINGULAR = 1e-9  # no joint feels a force along the stroke (no estimate)


@dataclass(frozen=True)
class LoadEvent:
    """A load contact: `t_s` when detected, `onset_t_s` the first sample above threshold, the push-back
    force then [N] and the end-effector (body frame) it acts on."""

    side: ArmSide
    t_s: float
    onset_t_s: float
    force_n: float
    p_e_body_m: Vec3f
    q_rad: Vec3f


def _columns(
    L1: float, L2: float, L3: float, s1: float, c1: float, s2: float, c2: float, s3: float, c3: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """d p / d q1, d q2, d q3 (x, y, z each) of the chain point at lengths (L1, L2, L3) (`arm._fk`)."""
    B = L2 + L3 * c3
    rho = L1 + B * c2
    h = L3 * s3
    return (
        0.0, rho * c1 - h * s1, rho * s1 + h * c1,
        -B * c2, -B * s2 * s1, B * s2 * c1,
        L3 * s3 * s2, -L3 * s3 * c2 * s1 + L3 * c3 * c1, L3 * s3 * c2 * c1 + L3 * c3 * s1,
    )  # fmt: skip


class ArmLoadModel:
    """One arm's weight on its joints, its end-effector Jacobian, and its current-to-torque factors."""

    __slots__ = ("_L", "_m", "_tpa", "pivot")

    def __init__(self, arm: ArmConfig) -> None:
        self._L = tuple(float(v) for v in arm.link_lengths_m)
        self._m = tuple(float(v) for v in arm.link_masses_kg)
        # JointState.current_a carries the joint's sign: joint torque = gear ratio x servo torque.
        self._tpa = tuple(s.gear_ratio * s.torque_per_amp_nm_a for s in arm.servos)
        self.pivot = tuple(float(v) for v in arm.pivot_body_m)

    def terms(
        self,
        q: Vec3f,
        current_a: Vec3f,
        g_body: Vec3f,
        d_body: Vec3f,
        alpha_body: Vec3f = (0.0, 0.0, 0.0),
    ) -> tuple[Vec3f, Vec3f, Vec3f, Vec3f] | None:
        """(r = tau_motor + Q per joint [N m], the weights w with F = w . (r - b) [1/m], the model's motor
        current per joint [A] before any bias, the end-effector from the pivot [m]); None when no joint
        feels a force along the stroke.

        `g_body` is the field the links' weight feels in the body frame: gravity less the vehicle's own
        acceleration [m/s^2]; `alpha_body` the body's angular acceleration [rad/s^2] (a link at p then
        feels -alpha x p more: a bump that turns the vehicle loads the joints through the arm's inertia).
        """
        L1, L2, L3 = self._L
        m1, m2, m3 = self._m
        s1, c1, s2, c2, s3, c3 = (
            math.sin(q[0]), math.cos(q[0]), math.sin(q[1]), math.cos(q[1]), math.sin(q[2]), math.cos(q[2]),
        )  # fmt: skip
        a = _columns(0.5 * L1, 0.0, 0.0, s1, c1, s2, c2, s3, c3)
        b = _columns(L1, 0.5 * L2, 0.0, s1, c1, s2, c2, s3, c3)
        c = _columns(L1, L2, 0.5 * L3, s1, c1, s2, c2, s3, c3)
        e = _columns(L1, L2, L3, s1, c1, s2, c2, s3, c3)
        gx, gy, gz = g_body
        fields = [(gx, gy, gz)] * 3
        ax, ay, az = alpha_body
        if ax or ay or az:
            px, py, pz = self.pivot
            fields = []
            for l1, l2, l3 in ((0.5 * L1, 0.0, 0.0), (L1, 0.5 * L2, 0.0), (L1, L2, 0.5 * L3)):
                B = l2 + l3 * c3
                rho = l1 + B * c2
                h = l3 * s3
                x, y, z = px - B * s2, py + rho * s1 + h * c1, pz - rho * c1 + h * s1
                fields.append((gx - (ay * z - az * y), gy - (az * x - ax * z), gz - (ax * y - ay * x)))
        (fa, fb, fc) = fields
        # Q_k = sum_i m_i field_i . d p_i / d q_k: the weight's (and inertia's) torque on joint k.
        Q = [0.0, 0.0, 0.0]
        for k in range(3):
            i = 3 * k
            Q[k] = (
                m1 * (fa[0] * a[i] + fa[1] * a[i + 1] + fa[2] * a[i + 2])
                + m2 * (fb[0] * b[i] + fb[1] * b[i + 1] + fb[2] * b[i + 2])
                + m3 * (fc[0] * c[i] + fc[1] * c[i + 1] + fc[2] * c[i + 2])
            )
        t1, t2, t3 = self._tpa
        r = (t1 * current_a[0] + Q[0], t2 * current_a[1] + Q[1], t3 * current_a[2] + Q[2])
        expected = (-Q[0] / t1, -Q[1] / t2, -Q[2] / t3)
        # A force F along -d gives the joints F c, c = -J_e^T d; each joint's torque is read with the noise
        # of its current times its torque factor, so the least-squares F weighs joint k by 1 / t_k^2.
        dx, dy, dz = d_body
        k0 = -(dx * e[0] + dy * e[1] + dz * e[2]) / (t1 * t1)
        k1 = -(dx * e[3] + dy * e[4] + dz * e[5]) / (t2 * t2)
        k2 = -(dx * e[6] + dy * e[7] + dz * e[8]) / (t3 * t3)
        norm = k0 * k0 * t1 * t1 + k1 * k1 * t2 * t2 + k2 * k2 * t3 * t3
        if not norm > _SINGULAR:
            return None
        B = L2 + L3 * c3
        rho = L1 + B * c2
        h = L3 * s3
        p_e = (-B * s2, rho * s1 + h * c1, -rho * c1 + h * s1)
        # F = -sum_j k_j (r_j - b_j) / sum_j k_j^2 t_j^2 (r = tau_motor + Q = -J^T f in balance).
        return r, (-k0 / norm, -k1 / norm, -k2 / norm), expected, p_e


def gravity_body(q_wxyz: tuple[float, float, float, float]) -> Vec3f:
    """The gravity vector in the body frame [m/s^2] (world NED down, turned into FRD): R^T (0, 0, g)."""
    return to_body(q_wxyz, (0.0, 0.0, GRAVITY_M_S2))


def to_body(q_wxyz: tuple[float, float, float, float], v: Vec3f) -> Vec3f:
    """A world NED vector in the body frame: R_wb^T v (R_wb world from body, of q_wxyz)."""
    w, x, y, z = q_wxyz
    vx, vy, vz = v
    return (
        (1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y + w * z) * vy + 2.0 * (x * z - w * y) * vz,
        2.0 * (x * y - w * z) * vx + (1.0 - 2.0 * (x * x + z * z)) * vy + 2.0 * (y * z + w * x) * vz,
        2.0 * (x * z + w * y) * vx + 2.0 * (y * z - w * x) * vy + (1.0 - 2.0 * (x * x + y * y)) * vz,
    )


class LoadChannel:
    """One arm's push-back force along its stroke and the contact detector on it.

    `arm()` at a stroke's start (its direction in the body frame); then `update()` per bus sample of this
    arm. States: learning the free-air load (the settle time, then the bias window), listening, latched
    after an event (until the force drops below the release level: a rejected press does not fire again
    while it goes on), or off for this stroke (`fault`: a current the model cannot explain).
    """

    __slots__ = (
        "_above", "_base_tc", "_bias", "_bias_end", "_bias_n", "_bias_start", "_count", "_d", "_last_t",
        "_latched", "_learn", "_max_bias", "_med", "_min", "_onset", "_release", "_ring", "_ring_i",
        "_ring_n", "_ring_sum", "_settle", "_stuck", "_stuck_a", "_threshold", "_window", "armed", "fault",
        "force_n", "model", "side",
    )  # fmt: skip

    def __init__(self, side: ArmSide, arm: ArmConfig, cfg: LoadDetectorConfig) -> None:
        self.side = side
        self.model = ArmLoadModel(arm)
        self._threshold = cfg.threshold_n
        self._release = cfg.threshold_n - cfg.hysteresis_n
        self._min = cfg.min_samples
        self._base_tc = cfg.baseline_time_constant_s
        self._settle = cfg.settle_s
        self._window = cfg.bias_window_s
        self._max_bias = cfg.max_bias_n
        self._stuck_a = cfg.stuck_current_a
        self.armed = False
        self.fault = ""  # why the channel is off for this stroke ("" while it works)
        self.force_n = 0.0  # the latest push-back force [N] (0 while learning)
        self._d: Vec3f = (0.0, 0.0, 1.0)
        self._bias = [0.0, 0.0, 0.0]
        self._bias_n = 0
        self._bias_start = self._bias_end = 0.0
        self._last_t = -math.inf
        self._above = self._latched = False
        self._count = 0
        self._onset = 0.0
        self._stuck = [0, 0, 0]
        self._learn: list[Vec3f] = []
        self._ring = [0.0] * cfg.average_samples
        self._ring_i = self._ring_n = 0
        self._ring_sum = 0.0
        self._med: list[float] = []

    def arm(self, t_s: float, d_body: Vec3f) -> None:
        """A stroke along `d_body` (unit) starts at t_s: learn its free-air load, then listen."""
        self.armed = True
        self.fault = ""
        self.force_n = 0.0
        self._d = d_body
        self._bias = [0.0, 0.0, 0.0]
        self._bias_n = 0
        self._bias_start = t_s + self._settle
        self._bias_end = self._bias_start + self._window
        self._last_t = t_s
        self._above = self._latched = False
        self._count = 0
        self._stuck = [0, 0, 0]
        self._learn = []
        self._ring = [0.0] * len(self._ring)
        self._ring_i = self._ring_n = 0
        self._ring_sum = 0.0
        self._med = []

    def disarm(self) -> None:
        self.armed = False
        self._above = self._latched = False

    @property
    def listening(self) -> bool:
        return self.armed and not self.fault and self._bias_n > 0 and self._last_t >= self._bias_end

    def update(
        self, t_s: float, q: Vec3f, current_a: Vec3f, g_body: Vec3f, alpha_body: Vec3f = (0.0, 0.0, 0.0)
    ) -> LoadEvent | None:
        """One bus sample of this arm (joint angles, currents, the field and angular acceleration of
        `ArmLoadModel.terms`); the event on the sample that detects a contact."""
        if not self.armed or self.fault or t_s < self._bias_start:
            return None
        if not (math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(q[2])):
            return None
        if not (math.isfinite(current_a[0]) and math.isfinite(current_a[1]) and math.isfinite(current_a[2])):
            return None
        got = self.model.terms(q, current_a, g_body, self._d, alpha_body)
        if got is None:
            return None
        r, w, expected, p_e = got
        stuck = self._stuck
        for k in range(3):
            # A dead current reading (a servo that reports 0 A) must not look like a load change.
            if current_a[k] == 0.0 and abs(expected[k]) > self._stuck_a and abs(w[k]) > 1e-3:
                stuck[k] += 1
                if stuck[k] >= 2:
                    self.fault = "current_stuck"
                    self.force_n = 0.0
                    return None
            else:
                stuck[k] = 0
        bias = self._bias
        dt = t_s - self._last_t
        self._last_t = t_s
        if t_s < self._bias_end:  # learning the free-air load
            self._learn.append(r)
            return None
        if self._bias_n == 0:
            # The median of the window: one current spike (a bus glitch, a gear tooth) must not set it.
            n = len(self._learn)
            if n == 0:
                self.fault = "no_bias"
                return None
            for k in range(3):
                col = sorted(v[k] for v in self._learn)
                bias[k] = 0.5 * (col[(n - 1) // 2] + col[n // 2])
            self._bias_n = n
            self._learn = []
            if abs(w[0] * bias[0] + w[1] * bias[1] + w[2] * bias[2]) > self._max_bias:
                self.fault = "bias_implausible"
                return None
        raw = this = w[0] * (r[0] - bias[0]) + w[1] * (r[1] - bias[1]) + w[2] * (r[2] - bias[2])
        # The median of the last five (a current spike, or two close together, is not a force), then a
        # short moving mean of those (one sample's current noise is ~0.1 N of force).
        med = self._med
        med.append(raw)
        if len(med) > 5:
            del med[0]
        raw = sorted(med)[len(med) // 2]
        ring, i = self._ring, self._ring_i
        self._ring_sum += raw - ring[i]
        ring[i] = raw
        self._ring_i = (i + 1) % len(ring)
        self._ring_n = min(self._ring_n + 1, len(ring))
        if self._ring_n < len(ring):
            return None
        f = self._ring_sum / len(ring)
        self.force_n = f
        if self._latched:
            # After an event: deaf until the force has dropped below the release level.
            if f < self._release:
                self._latched = False
            return None
        # Tracked only on quiet samples: a spike the median kept out of f must not walk the bias either.
        if abs(f) < self._release and abs(this) < self._release and self._base_tc > 0.0 and dt > 0.0:
            a = dt / self._base_tc if dt < self._base_tc else 1.0
            for k in range(3):
                bias[k] += a * (r[k] - bias[k])
        if f > self._threshold:
            if not self._above:
                self._above = True
                self._onset = t_s
                self._count = 0
            self._count += 1
        elif f < self._release:
            self._above = False
            self._count = 0
        if not self._above or self._count < self._min:
            return None
        self._above = False
        self._latched = True
        pv = self.model.pivot
        return LoadEvent(self.side, t_s, self._onset, f, (p_e[0] + pv[0], p_e[1] + pv[1], p_e[2] + pv[2]), q)
