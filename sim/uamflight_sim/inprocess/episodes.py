"""Ground truth of the arms' contacts with the roof in a SITL run: when each touch began, and the force.

`uamflight_sim.inprocess.run` samples the world every 5 ms; the wire world sends its onsets. A contact's
detection latency counts from the first touch of its episode, and its force at detection is the roof's
normal force on the arm then (issue #18).
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping
from dataclasses import dataclass, field

# A registered contact counts as true when its arm touched the roof at most this long before.
LATENCY_WINDOW_S = 10.0
# Touches of one arm closer than this to each other are one contact (the end-effector chatters on the roof
# while it presses): its latency counts from the first.
EPISODE_GAP_S = 0.5
# The roof's force on an arm at an instant: the mean of the truth samples this close to it (the contact
# chatters from one 5 ms sample to the next).
FORCE_HALF_WINDOW_S = 0.025


@dataclass
class ContactEpisodes:
    """Ground truth of each arm's contact with the roof: the onsets of its touches and (in-process) the
    normal force the roof exerts on it at each truth sample."""

    onsets: dict[str, list[float]] = field(default_factory=lambda: {"right": [], "left": []})
    touching: dict[str, bool] = field(default_factory=lambda: {"right": False, "left": False})
    force_t_s: list[float] = field(default_factory=list)
    force_n: dict[str, list[float]] = field(default_factory=lambda: {"right": [], "left": []})

    def update(self, t_s: float, links: set[str], force_n: Mapping[str, float] | None = None) -> None:
        for side in ("right", "left"):
            now = any(name.startswith(side) for name in links)
            if now and not self.touching[side]:
                self.onsets[side].append(t_s)
            self.touching[side] = now
        if force_n is not None:
            self.force_t_s.append(t_s)
            for side in ("right", "left"):
                self.force_n[side].append(force_n.get(side, 0.0))

    def first_touch(self, side: str, t_s: float) -> float | None:
        """The first touch of the contact `side` was in at t_s (touches < EPISODE_GAP_S apart are one)."""
        ons = self.onsets.get(side, [])
        i = bisect.bisect_right(ons, t_s + 1e-9) - 1
        if i < 0 or t_s - ons[i] > LATENCY_WINDOW_S:
            return None
        while i > 0 and ons[i] - ons[i - 1] < EPISODE_GAP_S:
            i -= 1
        return ons[i]

    def latency(self, side: str, t_s: float) -> float | None:
        """From the contact's first touch to t_s [s]; None when the arm touched nothing before t_s."""
        first = self.first_touch(side, t_s)
        return None if first is None else t_s - first

    def force_at(self, side: str, t_s: float | None) -> float | None:
        """The roof's normal force on the arm about t_s [N]; None without force samples (the wire world)."""
        ts = self.force_t_s
        if t_s is None or not ts or side not in self.force_n:
            return None
        lo = bisect.bisect_left(ts, t_s - FORCE_HALF_WINDOW_S)
        hi = bisect.bisect_right(ts, t_s + FORCE_HALF_WINDOW_S)
        if hi <= lo:
            return None
        f = self.force_n[side]
        return sum(f[lo:hi]) / (hi - lo)


__all__ = ["EPISODE_GAP_S", "FORCE_HALF_WINDOW_S", "LATENCY_WINDOW_S", "ContactEpisodes"]
