"""A fixed-bin histogram of delays: quantiles of a whole flight's samples in constant memory and time.

For the gyro sample's path latency (mission.pipeline): one `add` per sample at 250 Hz, so a list index
and an increment, no sorting; quantiles to the bin width (0.1 ms), the maximum exact.
"""

from __future__ import annotations

import math


class DelayHistogram:
    def __init__(self, bin_s: float = 1e-4, max_s: float = 0.1) -> None:
        self.bin_s = bin_s
        self._counts = [0] * (math.ceil(max_s / bin_s) + 1)  # the last bin holds everything above max_s
        self.n = 0
        self.max_s = 0.0

    def add(self, delay_s: float) -> None:
        d = delay_s if delay_s > 0.0 else 0.0
        i = int(d / self.bin_s)
        last = len(self._counts) - 1
        self._counts[i if i < last else last] += 1
        self.n += 1
        self.max_s = max(self.max_s, d)

    def quantile_s(self, q: float) -> float:
        """The upper edge of the bin holding the q-quantile (0 < q <= 1); 0 with no samples."""
        if self.n == 0:
            return 0.0
        need = q * self.n
        seen = 0
        last = len(self._counts) - 1
        for i, c in enumerate(self._counts):
            seen += c
            if seen >= need:
                return self.max_s if i == last else min((i + 1) * self.bin_s, self.max_s)
        return self.max_s
