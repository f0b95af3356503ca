"""The load channel's confirmation: a press stays and the body feels it; a spike, a knock, a bump do not.

See `uamflight.model.load` for the channel itself.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from uamflight.model.load import LoadEvent

if TYPE_CHECKING:
    from uamflight.config.load_detector import LoadDetectorConfig

Vec3f = tuple[float, float, float]
HOLD_S = 0.1  # a confirmed event is kept this long for the mission to read (five of its ticks)


class LoadConfirmer:
    """Persistence of one load event, and its agreement with the body torque.

    Fed the arm's force after the event for `confirm_s`: the mean over the window's last quarter must be
    at least `confirm_fraction` x threshold and `confirm_peak_ratio` x the peak since the event (a spike
    or a knock decays, a press stays). Then the body residual must point along the moment the force gives
    the vehicle, p_e x (-d) F: its component along it at least `torque_agreement` of that moment's size,
    unless the moment is too small to tell (`torque_agreement_min_nm`) or the gyro is silent (then the
    load channel stands alone: a gyro fault). A gyro that fell silent during the stroke is no gyro fault
    but the autopilot gone (a reboot cuts its samples and its motors at once: the falling vehicle's arms
    lose their weight, which reads as a load): "load_gyro_lost", no contact. A bump that turns the
    vehicle loads the arms' joints through their inertia much as a press would, and the body residual
    agrees with it; such a load reverses when the vehicle turns back, which is what the window's length
    is for. `why` says what failed: "load_decayed", "load_torque_disagrees" or "load_gyro_lost".
    """

    __slots__ = (
        "_agree", "_d", "_level", "_min_nm", "_n", "_ratio", "_sum", "_t_end", "_t_tail", "_window",
        "agreement", "decided_t_s", "event", "peak_n", "pending", "tail_mean_n", "verdict", "why",
    )  # fmt: skip

    def __init__(self, cfg: LoadDetectorConfig) -> None:
        self._window = cfg.confirm_s
        self._level = cfg.confirm_fraction * cfg.threshold_n
        self._ratio = cfg.confirm_peak_ratio
        self._agree = cfg.torque_agreement
        self._min_nm = cfg.torque_agreement_min_nm
        self._d: Vec3f = (0.0, 0.0, 1.0)
        self._t_end = self._t_tail = 0.0
        self._sum = 0.0
        self._n = 0
        self.event: LoadEvent | None = None
        self.verdict: bool | None = None
        self.decided_t_s: float | None = None
        self.pending = False
        self.peak_n = 0.0
        self.tail_mean_n = math.nan
        self.agreement = math.nan  # the body residual along the expected moment / its size, once decided
        self.why = ""

    def start(self, ev: LoadEvent, d_body: Vec3f) -> None:
        self.event, self._d = ev, d_body
        self.verdict = self.decided_t_s = None
        self.peak_n = ev.force_n
        self.tail_mean_n = self.agreement = math.nan
        self.why = ""
        self._t_end = ev.t_s + self._window
        self._t_tail = ev.t_s + 0.75 * self._window
        self._sum, self._n = 0.0, 0
        self.pending = True
        if self._window <= 0.0:
            self.verdict, self.decided_t_s, self.pending = True, ev.t_s, False

    def cancel(self) -> None:
        if self.pending:
            self.event = None
            self.pending = False

    def holds(self, t_s: float) -> bool:
        """A confirmed event waits for the mission, which reads verdicts once a control tick (50 Hz) while
        the bus samples come at 100 Hz: a new event of the same press 10 ms later must not replace it
        (it did: a confirmed contact lost, the flight and its replay apart). Held `HOLD_S`, not until
        the mission reads it: an event the mission did not register (another arm's, too close to a
        contact) must not keep the next one out for the rest of the stroke."""
        t = self.decided_t_s
        return self.verdict is True and t is not None and t_s < t + HOLD_S

    def release(self) -> None:
        """A new stroke: a confirmed event from the last one is spent."""
        if not self.pending:
            self.event, self.verdict, self.decided_t_s = None, None, None

    def update(
        self, t_s: float, force_n: float, tau_nm: Vec3f, torque_live: bool, gyro_lost: bool = False
    ) -> None:
        """One force sample of the event's arm after the event, with the latest body residual [N m];
        `torque_live`: the gyro is streaming; `gyro_lost`: it streamed in this stroke and stopped."""
        if not math.isfinite(force_n):
            return
        self.peak_n = max(self.peak_n, force_n)
        if t_s >= self._t_tail:
            self._sum += force_n
            self._n += 1
        if t_s < self._t_end or self._n == 0:
            return
        mean = self._sum / self._n
        self.tail_mean_n = mean
        self.decided_t_s, self.pending = t_s, False
        if not (mean >= self._level and mean >= self._ratio * self.peak_n):
            self.verdict, self.why = False, "load_decayed"
            return
        if not torque_live and gyro_lost:
            self.verdict, self.why = False, "load_gyro_lost"
            return
        ev = self.event
        assert ev is not None
        px, py, pz = ev.p_e_body_m
        dx, dy, dz = self._d
        # The moment of a force F along -d at p_e: p_e x (-d) F.
        mx, my, mz = (-(py * dz - pz * dy) * mean, -(pz * dx - px * dz) * mean, -(px * dy - py * dx) * mean)
        size = math.sqrt(mx * mx + my * my + mz * mz)
        if not torque_live or size < self._min_nm:
            self.verdict = True
            return
        along = (tau_nm[0] * mx + tau_nm[1] * my + tau_nm[2] * mz) / size
        self.agreement = along / size
        self.verdict = self.agreement >= self._agree
        if not self.verdict:
            self.why = "load_torque_disagrees"
