"""Trim a joint command onto its goal by the encoder: the loop the servo leaves open under load.

A position servo under load settles short of its goal: an STS3215 holds 4-8 counts (0.35-0.7 deg) off
under 0.15 N m, more with gear backlash, which its output-shaft encoder sees (notes/hardware-errors.md
rows 1a, 1b, 1d). Waiting longer does not help. Once every joint of an arm has stopped moving (its reading
changed by less than `still_rad` for `settle_s`) and one is still outside the tolerance, its command is
shifted by the error that remains, as often as needed, up to `max_trim_rad` in all: a joint held further
off (an obstacle, a stop) is not pushed harder, and the caller's timeout decides.

Pure and scalar: the caller feeds the measured joints each tick and sends the command it gets back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Joints = tuple[float, float, float]

#: A joint whose reading moved less than this over `SETTLE_S` has settled [rad] (about 3 counts of a
#: 4096-count servo; the reading's own noise is 1 count).
STILL_RAD = 0.004
SETTLE_S = 0.3
#: The most a command is shifted from its goal [rad] (3.4 deg: more than a loaded servo's error).
MAX_TRIM_RAD = 0.06


@dataclass
class JointTrim:
    goal_rad: Joints
    tol_rad: float
    settle_s: float = SETTLE_S
    still_rad: float = STILL_RAD
    max_trim_rad: float = MAX_TRIM_RAD
    trim_rad: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _ref_t_s: float | None = None
    _ref_q: Joints = (0.0, 0.0, 0.0)

    def command(self) -> Joints:
        g, d = self.goal_rad, self.trim_rad
        return (g[0] + d[0], g[1] + d[1], g[2] + d[2])

    def update(self, t_s: float, q_rad: Joints) -> Joints | None:
        """The measured joints at t_s; a new command when the trim changed, else None."""
        ref = self._ref_q
        if self._ref_t_s is None or max(abs(a - b) for a, b in zip(q_rad, ref, strict=True)) > self.still_rad:
            self._ref_t_s, self._ref_q = t_s, q_rad  # still moving: settling starts again from here
            return None
        if t_s - self._ref_t_s < self.settle_s:
            return None
        changed = False
        for j in range(3):
            err = self.goal_rad[j] - q_rad[j]
            if abs(err) <= self.tol_rad:
                continue
            new = max(-self.max_trim_rad, min(self.max_trim_rad, self.trim_rad[j] + err))
            if new != self.trim_rad[j]:
                self.trim_rad[j] = new
                changed = True
        self._ref_t_s = t_s  # give the new command its own settling time
        return self.command() if changed else None
