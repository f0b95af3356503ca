"""Rate-step filter: spikes are dropped, hover noise and real manoeuvres pass, real steps re-reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from uamflight.config import GyroFilterConfig
from uamflight.model.gyro_filter import RateStepFilter

DT = 0.004  # 250 Hz, the SITL's and the bench's gyro rate
NOISE = 0.033  # rad/s, the real hover log's sample-to-sample noise (0.02-0.06)


def _flt(step: float = 1.0, n: int = 3, gap: float = 0.1) -> RateStepFilter:
    return RateStepFilter(step, n, gap)


def _run(f: RateStepFilter, w: np.ndarray, t0: float = 0.0) -> list[bool]:
    return [f.accept(t0 + i * DT, float(x), float(y), float(z)) for i, (x, y, z) in enumerate(w)]


def _noise(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, NOISE, (n, 3))


def test_hover_noise_passes_untouched() -> None:
    f = _flt()
    assert all(_run(f, _noise(int(60 / DT))))
    assert f.dropped == 0 and f.rereferenced == 0


@pytest.mark.parametrize("size", [3.0, 10.0])
def test_spikes_on_random_axes_and_signs_are_dropped_exactly(size: float) -> None:
    rng = np.random.default_rng(7)
    n = int(120 / DT)
    w = _noise(n, seed=1)
    spiked = rng.random(n) < 5.0 * DT  # 5 Hz, as the gyro-spikes-big fault set
    axes = rng.integers(0, 3, n)
    signs = np.where(rng.random(n) < 0.5, -size, size)
    for i in np.flatnonzero(spiked):
        w[i, axes[i]] += signs[i]
    f = _flt()
    kept = _run(f, w)
    assert spiked.sum() > 500
    # Every spike withheld, every other sample kept (runs of spikes do not agree: no re-reference).
    assert [not k for k in kept] == spiked.tolist()
    assert f.dropped == spiked.sum() and f.rereferenced == 0


def test_a_train_of_disagreeing_spikes_never_becomes_the_reference() -> None:
    f = _flt(n=3)
    base = [(0.0, 0.0, 0.0)] * 5
    train = [(10.0, 0.0, 0.0), (0.0, -10.0, 0.0), (0.0, 0.0, 10.0), (-10.0, 0.0, 0.0), (0.0, 10.0, 0.0)]
    kept = _run(f, np.array([*base, *train, *base]))
    assert kept == [True] * 5 + [False] * 5 + [True] * 5
    assert f.rereferenced == 0


@pytest.mark.parametrize("accel_rad_s2", [30.0, 125.0])
def test_a_fast_real_manoeuvre_passes(accel_rad_s2: float) -> None:
    """A roll doublet at 30 rad/s^2 (a brisk manoeuvre) and at 125 rad/s^2 (beyond this vehicle's rotors:
    0.5 rad/s per sample): every sample reaches the observer."""
    t = np.arange(int(1.0 / DT)) * DT
    # +a for 0.1 s, -a for 0.2 s, +a for 0.1 s: up to 0.1 a rad/s and back through -0.1 a.
    acc = np.where(t < 0.1, 1.0, np.where(t < 0.3, -1.0, np.where(t < 0.4, 1.0, 0.0))) * accel_rad_s2
    w = _noise(len(t), seed=3)
    w[:, 0] += np.cumsum(acc) * DT
    w[:, 2] += 0.5 * np.cumsum(acc) * DT  # yaw along
    f = _flt()
    assert all(_run(f, w))
    assert f.dropped == 0 and np.max(np.abs(w[:, 0])) > 0.1 * accel_rad_s2 * 0.9


def test_a_real_step_becomes_the_new_reference_after_n_samples() -> None:
    """A 2 rad/s bias jump (a sensor fault, a re-zeroed IMU): 2 samples withheld, the 3rd kept, then all."""
    w = _noise(400, seed=4)
    w[200:, 0] += 2.0
    f = _flt(n=3)
    kept = _run(f, w)
    assert kept[:200] == [True] * 200
    assert kept[200:203] == [False, False, True]
    assert all(kept[203:])
    assert f.dropped == 2 and f.rereferenced == 1


def test_a_long_gap_accepts_the_next_sample_whatever_its_rate() -> None:
    f = _flt(gap=0.1)
    assert f.accept(0.0, 0.0, 0.0, 0.0)
    assert not f.accept(0.05, 5.0, 0.0, 0.0)  # within the gap: a spike
    assert f.accept(0.2, 5.0, 0.0, 0.0)  # 0.2 s after the last kept sample: the observer re-references too
    assert f.accept(0.204, 5.02, 0.0, 0.0)


def test_the_first_sample_is_kept_whatever_its_rate() -> None:
    f = _flt()
    assert f.accept(10.0, 4.0, -3.0, 2.0) and f.accept(10.004, 4.01, -3.0, 2.0)


def test_non_finite_samples_are_dropped_and_never_the_reference() -> None:
    f = _flt()
    assert f.accept(0.0, 0.1, 0.0, 0.0)
    for k, bad in enumerate((math.nan, math.inf, -math.inf)):
        assert not f.accept(0.004 * (k + 1), bad, 0.0, 0.0)
    assert f.accept(0.02, 0.12, 0.0, 0.0) and f.dropped == 3
    f.reset()
    assert not f.accept(1.0, math.nan, 0.0, 0.0)  # not even as the first sample


def test_config_is_bounded_and_zero_switches_it_off() -> None:
    assert RateStepFilter.from_config(GyroFilterConfig(max_step_rad_s=0.0), 0.1) is None
    f = RateStepFilter.from_config(GyroFilterConfig(), 0.1)
    assert f is not None
    for bad in ({"max_step_rad_s": -1.0}, {"max_step_rad_s": 100.0}, {"rereference_after_samples": 1},
                {"max_step_rad_s": math.nan}, {"unknown": 1}):  # fmt: skip
        with pytest.raises(ValidationError):
            GyroFilterConfig.model_validate(bad)
    with pytest.raises(ValueError):
        RateStepFilter(1.0, 1, 0.1)
