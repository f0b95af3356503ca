"""Error models of the real arms and autopilot (pure: no PyBullet; deterministic for a seed).

Per joint, from the motor to the tip (docs/sim-fidelity.md has every number and its source):

    goal --servo loop--> servo output (encoder) --external stage--> joint --link--> tip

- zero offset z: the app's angle is the encoder's plus z, drawn once per run (power-up homing); the
  servo drives the *app's* angle to the goal, so the true joint sits z away and the app never knows;
- servo backlash and loop compliance (inside the servo, before its output encoder): the output misses
  the goal by e_s; the encoder sees it;
- external stage backlash and compliance (belt or printed gears after the encoder, only on joints with
  a gear ratio other than 1): the joint is e_x away from the encoder; not seen;
- link flex: the tip moves k F under the contact force F; for the rigid PyBullet link that is the
  elbow (q3) turned by k M / L3^2 for a moment M about it, i.e. a series compliance k / L3^2; not seen.
Backlash is a dead band of width b that the load torque takes up (fully above `TAKE_UP_NM` at the
joint); compliance is a deflection c tau along the load. PyBullet's joint is the true joint.
- Free arm: PyBullet's target is goal - z + e_s + e_x, the deflections following the load (the negative
  of PyBullet's motor torque) through a first-order filter with the servo loop's time constant.
- Arm touching the roof: PyBullet's stiff motor against a rigid contact gives no usable load (it
  pushes up to stall whenever its target is past the roof), and feeding that back would chatter. So
  the target shifts hold, and the load is the one the compliant chain would carry: the torque tau
  whose total deflection d(tau) equals how far the roof holds the joint from the undeflected goal
  (capped at the servo's stall torque). The encoder then reads q - e_x(tau) - flex(tau).
Either way the encoder reports q - (unseen deflection) + z, the app's frame.

Also here: the joint-state delay line, the current LSB, the mocap delay and the attitude errors.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Generic, TypeVar

import numpy as np

from uamflight.model.frames import euler_to_quat, quat_mul
from uamflight_sim.scenario.hardware import HardwareConfig

T = TypeVar("T")
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
DEG = math.pi / 180.0
#: A joint's zero error is drawn N(0, std) and clipped here [deg]: "up to ~5 deg seen in practice"
#: (notes/hardware-errors.md row 1f). Unclipped, a 3 deg std drew 7 deg, past any cited figure.
ZERO_OFFSET_MAX_DEG = 5.0
#: Load torque that takes a dead band up fully, at the stage (gear friction; ASSUMPTION, see the docs) [N m].
TAKE_UP_NM = 0.05
#: Time constant of the deflections' response to the load (the servo loop's, physics.servos) [s].
FILTER_S = 0.04
#: A deflection change this large re-sends a target (a quarter of the finest joint count, 0.022 deg) [rad].
RESEND_RAD = 1e-4
#: Index of the elbow (q3) within an arm's three joints.
ELBOW = 2


def hardware_rng(seed: int) -> np.random.Generator:
    """The hardware draws' own generator: the shared noise streams stay as they were."""
    return np.random.default_rng([seed, 0x4857])


def dead_band(tau_load_nm: float, width_rad: float, take_up_nm: float) -> float:
    """Where the play leaves the driven side: -w/2..w/2 along the load, linear until taken up [rad]."""
    if width_rad == 0.0:
        return 0.0
    x = tau_load_nm / take_up_nm
    return 0.5 * width_rad * (1.0 if x > 1.0 else -1.0 if x < -1.0 else x)


class ChainJoint:
    """One joint's transmission: seen (servo) and unseen (stage + flex) deflection under a load torque."""

    __slots__ = ("_table", "b_s", "b_x", "c_f", "c_s", "c_x", "t_s", "t_x")

    def __init__(self, b_s: float, c_s: float, t_s: float, b_x: float, c_x: float, c_f: float) -> None:
        self.b_s, self.c_s, self.t_s = b_s, c_s, t_s
        self.b_x, self.c_x, self.t_x = b_x, c_x, TAKE_UP_NM
        self.c_f = c_f
        self._table: tuple[float, list[float], list[float]] | None = None

    def seen(self, load: float) -> float:
        return dead_band(load, self.b_s, self.t_s) + self.c_s * load

    def unseen(self, load: float, contact: bool) -> float:
        flex = self.c_f * load if contact else 0.0
        return dead_band(load, self.b_x, self.t_x) + self.c_x * load + flex

    def total(self, load: float) -> float:
        return self.seen(load) + self.unseen(load, True)

    def load_for(self, deflection: float, cap_nm: float) -> float:
        """The load whose total deflection (contact: flex included) is `deflection`, within +-cap [N m].

        d(tau) is piecewise linear and increasing: solve on the segment between its breakpoints (the
        breakpoints and their deflections are tabulated once per cap: this runs per joint per bus cycle)."""
        table = self._table
        if table is None or table[0] != cap_nm:
            knots = sorted(
                {-cap_nm, cap_nm, *(k for t in (self.t_s, self.t_x) for k in (-t, t) if t < cap_nm)}
            )
            table = self._table = (cap_nm, knots, [self.total(k) for k in knots])
        _, taus, ds = table
        if deflection <= ds[0]:
            return taus[0]
        for i in range(1, len(taus)):
            d_hi = ds[i]
            if deflection <= d_hi:
                d_lo = ds[i - 1]
                if d_hi == d_lo:
                    return taus[i - 1]
                return taus[i - 1] + (taus[i] - taus[i - 1]) * (deflection - d_lo) / (d_hi - d_lo)
        return taus[-1]


class JointHardware:
    """The six joints' zero offsets and deflections (order of physics.servos: right q1..q3, left q1..q3)."""

    def __init__(
        self,
        hw: HardwareConfig,
        ratios: Sequence[float],
        stall_nm: Sequence[float],
        elbow_lengths_m: tuple[float, float],
        seed: int,
        bus_dt_s: float,
    ) -> None:
        n = len(ratios)
        z = hardware_rng(seed).standard_normal(n) * (hw.joint_zero_offset_deg_std * DEG)
        cap = ZERO_OFFSET_MAX_DEG * DEG
        self.zero_offset_rad = [max(-cap, min(cap, float(v))) for v in z]
        self.stall_nm = list(stall_nm)
        self.chain: list[ChainJoint] = []
        for j, r in enumerate(ratios):
            ext = r != 1.0  # only the joints with an external gear or belt stage
            c_f = 0.0
            if j % 3 == ELBOW:
                length = elbow_lengths_m[j // 3]
                c_f = hw.link_flex_m_per_n / (length * length)
            self.chain.append(
                ChainJoint(
                    # Seen at the joint: servo backlash / N, compliance / N^2, take-up torque x N.
                    hw.servo_backlash_deg * DEG / r,
                    hw.servo_compliance_deg_per_nm * DEG / (r * r),
                    TAKE_UP_NM * r,
                    hw.ext_stage_backlash_deg * DEG if ext else 0.0,
                    hw.ext_stage_compliance_deg_per_nm * DEG if ext else 0.0,
                    c_f,
                )
            )
        self.alpha = bus_dt_s / (FILTER_S + bus_dt_s)
        self.e_servo = [0.0] * n
        self.e_ext = [0.0] * n  # what the encoder does not see
        self.touching = [
            False
        ] * n  # per joint: its arm touches the roof (set by SimulatedSystem each bus cycle)
        self._sent = [0.0] * n  # the deflection in the target PyBullet has
        self._primed = False

    def target(self, j: int, goal_rad: float) -> float:
        """PyBullet's target for joint j when the app's goal is goal_rad."""
        return goal_rad - self.zero_offset_rad[j] + self.e_servo[j] + self.e_ext[j]

    def sent_target(self, j: int, goal_rad: float) -> float:
        """`target`, recorded as what PyBullet now has."""
        self.sent(j)
        return self.target(j, goal_rad)

    def encoder(self, j: int, q_true_rad: float, goal_rad: float) -> float:
        """The app-frame angle the encoder reports for the true joint angle (before quantization)."""
        z = self.zero_offset_rad[j]
        if not self.touching[j]:
            return q_true_rad - self.e_ext[j] + z
        ch = self.chain[j]
        load = ch.load_for(q_true_rad - (goal_rad - z), self.stall_nm[j])
        return q_true_rad - ch.unseen(load, True) + z

    def update(self, tau_motor_nm: Sequence[float]) -> list[int]:
        """Free joints' deflections follow their load (held while touching); the joints to re-send.

        A target is re-sent to PyBullet only once it moved `RESEND_RAD` from the one sent (a PyBullet call
        per joint and bus cycle would cost a quarter of the physics' time in hover)."""
        a = 1.0 if not self._primed else self.alpha
        self._primed = True
        resend: list[int] = []
        for j, tau_m in enumerate(tau_motor_nm):
            if self.touching[j]:
                continue
            load = -tau_m
            ch = self.chain[j]
            es = self.e_servo[j] + a * (ch.seen(load) - self.e_servo[j])
            ex = self.e_ext[j] + a * (ch.unseen(load, False) - self.e_ext[j])
            self.e_servo[j], self.e_ext[j] = es, ex
            if abs(es + ex - self._sent[j]) > RESEND_RAD:
                resend.append(j)
        return resend

    def sent(self, j: int) -> None:
        """Joint j's target went to PyBullet with the present deflections."""
        self._sent[j] = self.e_servo[j] + self.e_ext[j]


class DelayLine(Generic[T]):
    """Hands out, at each push, the newest item at least `latency_s` old (the first one until then)."""

    def __init__(self, latency_s: float) -> None:
        self.latency_s = latency_s
        self._q: deque[tuple[float, T]] = deque()

    def push(self, t_s: float, item: T) -> T:
        q = self._q
        q.append((t_s, item))
        due = t_s - self.latency_s + 1e-9
        while len(q) > 1 and q[1][0] <= due:
            q.popleft()
        return q[0][1]


class PositionDelay:
    """A position as it was `latency_s` ago, linearly interpolated between the samples pushed."""

    def __init__(self, latency_s: float) -> None:
        self.latency_s = latency_s
        self._q: deque[tuple[float, Vec3]] = deque()

    def reset(self) -> None:
        self._q.clear()

    def push(self, t_s: float, p: Vec3) -> Vec3:
        q = self._q
        q.append((t_s, p))
        due = t_s - self.latency_s
        while len(q) > 2 and q[1][0] <= due:
            q.popleft()
        t0, p0 = q[0]
        if len(q) == 1 or due <= t0:
            return p0
        t1, p1 = q[1]
        w = min(1.0, (due - t0) / (t1 - t0))
        return (p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1]), p0[2] + w * (p1[2] - p0[2]))


def quantize(value: float, lsb: float) -> float:
    return value if lsb == 0.0 else round(value / lsb) * lsb


def yaw_of(q: Quat) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class AttitudeErrors:
    """The estimate's attitude with the real setup's errors (PX4 with EKF2_EV_CTRL 11: mocap yaw only).

    Roll and pitch come from the IMU: off by the level bias (a body-frame rotation). Yaw comes from the
    mocap rigid body, which is rotated against the body frame by the misalignment: the estimate's yaw is
    that rigid body's yaw, so its roll and pitch misalignment enter only through the yaw of a tilted body.
    That yaw offset is refreshed at the mocap (position) rate, `mocap_sample`; `apply` runs at the
    attitude rate and costs two quaternion products.
    """

    def __init__(self, hw: HardwareConfig) -> None:
        r, p, y = (v * DEG for v in hw.mocap_misalignment_deg)
        self._mis = euler_to_quat(r, p, y)
        self._level = euler_to_quat(hw.level_bias_deg[0] * DEG, hw.level_bias_deg[1] * DEG, 0.0)
        self.on = hw.mocap_misalignment_deg != (0.0, 0.0, 0.0) or hw.level_bias_deg != (0.0, 0.0)
        self._yaw_q: Quat = (math.cos(y / 2), 0.0, 0.0, math.sin(y / 2))

    def mocap_sample(self, q_true: Quat) -> None:
        """A new mocap sample: the yaw offset of the rigid body at this attitude."""
        dyaw = yaw_of(quat_mul(q_true, self._mis)) - yaw_of(q_true)
        self._yaw_q = (math.cos(dyaw / 2), 0.0, 0.0, math.sin(dyaw / 2))

    def apply(self, q_true: Quat) -> Quat:
        if not self.on:
            return q_true
        q = quat_mul(quat_mul(self._yaw_q, q_true), self._level)
        return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])
