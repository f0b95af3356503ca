"""The delay histogram (model.latency): quantiles to its bin width, the maximum exact."""

from __future__ import annotations

import numpy as np
import pytest

from uamflight.model.latency import DelayHistogram


def test_quantiles_match_numpys_to_a_bin() -> None:
    rng = np.random.default_rng(5)
    delays = rng.gamma(2.0, 0.0008, 20_000)  # ~1.6 ms mean, a tail to ~10 ms
    h = DelayHistogram()
    for d in delays:
        h.add(float(d))
    assert h.n == len(delays) and h.max_s == pytest.approx(float(delays.max()))
    for q in (0.5, 0.9, 0.99):
        assert abs(h.quantile_s(q) - float(np.quantile(delays, q))) <= h.bin_s


def test_negative_delays_count_as_zero_and_the_overflow_bin_keeps_the_maximum() -> None:
    h = DelayHistogram(bin_s=1e-3, max_s=0.01)
    for d in (-0.002, 0.0005, 0.5):
        h.add(d)
    assert h.quantile_s(0.34) == pytest.approx(0.001) and h.max_s == 0.5 and h.quantile_s(1.0) == 0.5
    assert DelayHistogram().quantile_s(0.99) == 0.0
