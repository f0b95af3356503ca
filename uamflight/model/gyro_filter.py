"""Rate-step filter on the gyro: drop one-sample spikes before they reach the momentum observer.

The observer differentiates the momentum, so a one-sample rate spike of 10 rad/s is a torque pulse of
I * 10 / dt: it crosses the contact threshold and is localized like a touch. A body's rate cannot jump
like that (the rotors give this vehicle ~100 rad/s^2; 1 rad/s per 4 ms sample is 250 rad/s^2), so a
sample further than `max_step_rad_s` from the last kept one on any axis is dropped, and the observer
integrates over the longer interval to the next kept sample (its interval mean stays exact).

A real step (a bias jump, a sensor re-zero) must not be blocked for ever: when `rereference_after`
consecutive outlying samples agree with each other (each within the step of the one before), the last
of them is kept and becomes the reference (the ones before it stay dropped). Spikes on random axes and
signs do not agree. Whatever happens, a sample more than `max_gap_s` after the last kept one is kept
(the observer re-references its momentum after such a gap anyway). Non-finite samples are dropped (the
observer would ignore them too).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uamflight.config.mission import GyroFilterConfig


class RateStepFilter:
    """Scalar, per-sample: `accept(t, wx, wy, wz)` is True for a sample the observer should see."""

    __slots__ = ("_cand", "_max_gap", "_n_agree", "_need", "_ref", "_step", "_t", "dropped", "rereferenced")

    def __init__(self, max_step_rad_s: float, rereference_after: int, max_gap_s: float) -> None:
        if not max_step_rad_s > 0.0 or rereference_after < 2 or not max_gap_s > 0.0:
            raise ValueError("max_step_rad_s and max_gap_s must be > 0, rereference_after >= 2")
        self._step = max_step_rad_s
        self._need = rereference_after
        self._max_gap = max_gap_s
        self.dropped = 0  # samples withheld from the observer
        self.rereferenced = 0  # real steps taken as the new reference
        self.reset()

    @classmethod
    def from_config(cls, cfg: GyroFilterConfig, max_gap_s: float) -> RateStepFilter | None:
        """The configured filter, or None when it is off (max_step_rad_s = 0)."""
        if cfg.max_step_rad_s <= 0.0:
            return None
        return cls(cfg.max_step_rad_s, cfg.rereference_after_samples, max_gap_s)

    def reset(self) -> None:
        """Forget the reference: the next finite sample is kept (the counters stay)."""
        self._t = -math.inf
        self._ref = (0.0, 0.0, 0.0)  # the last kept sample
        self._cand = (0.0, 0.0, 0.0)  # the last outlier
        self._n_agree = 0  # outliers in a row that agree with each other

    def accept(self, t_s: float, wx: float, wy: float, wz: float) -> bool:
        step = self._step
        x, y, z = self._ref
        # NaN fails every comparison: a non-finite sample never takes this branch.
        if -step <= wx - x <= step and -step <= wy - y <= step and -step <= wz - z <= step:
            self._ref = (wx, wy, wz)
            self._t = t_s
            if self._n_agree:
                self._n_agree = 0
            return True
        return self._outlier(t_s, wx, wy, wz)

    def _outlier(self, t_s: float, wx: float, wy: float, wz: float) -> bool:
        if not (math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            self.dropped += 1
            return False
        if t_s - self._t > self._max_gap:
            self._ref, self._t, self._n_agree = (wx, wy, wz), t_s, 0
            return True
        step = self._step
        cx, cy, cz = self._cand
        agrees = self._n_agree > 0 and abs(wx - cx) <= step and abs(wy - cy) <= step and abs(wz - cz) <= step
        self._n_agree = self._n_agree + 1 if agrees else 1
        self._cand = (wx, wy, wz)
        if self._n_agree >= self._need:
            # A real step: this sample is the new reference (the earlier ones of the run stay dropped).
            self._ref, self._t, self._n_agree = (wx, wy, wz), t_s, 0
            self.rereferenced += 1
            return True
        self.dropped += 1
        return False
