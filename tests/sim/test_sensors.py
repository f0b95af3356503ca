"""uamflight_sim.plant.sensors on their own (no PyBullet): noise std, bias, bias random walk, estimate and
disturbance
statistics for a seed. Expected values come from the NoiseConfig; tolerances are a few standard errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight_sim.plant.sensors import BATCH, Disturbance, Estimate, Gyro, NormalStream, VectorStream
from uamflight_sim.scenario import NoiseConfig

RATE_HZ = 250.0


def _rng(seed: int = 7) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_streams_are_the_generators_normals_in_order() -> None:
    ref = _rng().standard_normal(BATCH + 3).tolist()
    s = NormalStream(_rng())
    assert [s.next() for _ in range(BATCH + 3)][:BATCH] == ref[:BATCH]  # one batch, then the next
    rows = VectorStream(_rng(), 4)
    assert rows.next() + rows.next() == ref[:8]


def test_same_seed_same_gyro_samples_other_seed_other_samples() -> None:
    noise = NoiseConfig()

    def run(seed: int) -> list[tuple[float, float, float]]:
        g = Gyro(noise, RATE_HZ, _rng(seed))
        return [g.sample(0.1, 0.0, -0.2) for _ in range(100)]

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_gyro_white_noise_std_per_axis() -> None:
    noise = NoiseConfig(gyro_bias_walk_rad_s2=0.0, gyro_bias_rad_s=0.0)
    g = Gyro(noise, RATE_HZ, _rng())
    n = 20000
    x = np.array([g.sample(0.0, 0.0, 0.0) for _ in range(n)])
    assert x.mean(axis=0) == pytest.approx(
        [0.0, 0.0, 0.0], abs=4.0 * max(noise.gyro_noise_rad_s) / math.sqrt(n)
    )
    # std of a sample std: sigma / sqrt(2 n), about 0.5 % here.
    assert x.std(axis=0) == pytest.approx(noise.gyro_noise_rad_s, rel=0.025)


def test_gyro_initial_bias_is_drawn_with_its_std_and_shifts_the_mean() -> None:
    noise = NoiseConfig(gyro_bias_walk_rad_s2=0.0, gyro_bias_rad_s=0.01)
    biases = np.array([Gyro(noise, RATE_HZ, _rng(s)).bias for s in range(1000)])
    assert biases.std() == pytest.approx(0.01, rel=0.05)
    g = Gyro(noise.model_copy(update={"gyro_noise_rad_s": (0.0, 0.0, 0.0)}), RATE_HZ, _rng(5))
    b = list(g.bias)
    assert g.sample(1.0, 2.0, 3.0) == pytest.approx((1.0 + b[0], 2.0 + b[1], 3.0 + b[2]))


def test_gyro_bias_walk_grows_with_the_square_root_of_time() -> None:
    walk = 0.01  # rad/s per sqrt(s)
    noise = NoiseConfig(gyro_bias_walk_rad_s2=walk, gyro_bias_rad_s=0.0, gyro_noise_rad_s=(0.0, 0.0, 0.0))
    t_s, runs = 4.0, 300
    n = round(t_s * RATE_HZ)
    end = []
    for seed in range(runs):
        g = Gyro(noise, RATE_HZ, _rng(seed))
        for _ in range(n):
            out = g.sample(0.0, 0.0, 0.0)
        end.append(out)
    # A random walk of n steps of std walk * sqrt(dt): std walk * sqrt(t) (3 axes x 300 runs).
    assert np.std(end) == pytest.approx(walk * math.sqrt(t_s), rel=0.08)


def test_the_autopilots_gyro_has_no_bias() -> None:
    noise = NoiseConfig(gyro_noise_rad_s=(0.0, 0.0, 0.0))
    g = Gyro(noise, 500.0, _rng(), bias=False)
    assert g.bias == [0.0, 0.0, 0.0] and g.walk == 0.0
    assert all(g.sample(0.5, -0.5, 0.25) == (0.5, -0.5, 0.25) for _ in range(10))


def test_estimate_noise_std() -> None:
    noise = NoiseConfig(mocap_position_m=0.002, velocity_m_s=0.01, attitude_rad=0.01)
    est = Estimate(noise, _rng())
    n = 10000
    pos = np.array([est.position((1.0, 2.0, -3.0)) for _ in range(n)])
    vel = np.array([est.velocity((0.0, 0.0, 0.0)) for _ in range(n)])
    assert pos.mean(axis=0) == pytest.approx([1.0, 2.0, -3.0], abs=1e-4)
    assert pos.std(axis=0) == pytest.approx([0.002] * 3, rel=0.04)
    assert vel.std(axis=0) == pytest.approx([0.01] * 3, rel=0.04)
    # Attitude: a small rotation of std attitude_rad about each body axis, unit quaternions.
    qs = np.array([est.attitude((1.0, 0.0, 0.0, 0.0)) for _ in range(n)])
    assert np.linalg.norm(qs, axis=1) == pytest.approx(np.ones(n))
    assert (2.0 * qs[:, 1:]).std(axis=0) == pytest.approx([0.01] * 3, rel=0.04)


def test_zero_attitude_noise_returns_the_truth() -> None:
    est = Estimate(NoiseConfig(attitude_rad=0.0), _rng())
    q = (0.5, 0.5, -0.5, 0.5)
    assert est.attitude(q) is q


def test_disturbance_is_first_order_noise_with_its_std_and_bandwidth() -> None:
    noise = NoiseConfig(disturbance_torque_nm=(0.06, 0.06, 0.01), disturbance_bandwidth_hz=2.0)
    dt = 0.004
    d = Disturbance(noise, dt, _rng())
    x = np.array([d.step() for _ in range(60000)])[5000:]  # past the start-up from zero
    a = math.exp(-2.0 * math.pi * 2.0 * dt)
    # 55000 samples with a correlation time of 1 / (2 pi 2 Hz) = 80 ms (20 steps): ~ 2700 independent.
    assert x.std(axis=0) == pytest.approx([0.06, 0.06, 0.01], rel=0.06)
    lag1 = float(np.corrcoef(x[:-1, 0], x[1:, 0])[0, 1])
    assert lag1 == pytest.approx(a, abs=0.005)


def test_no_disturbance_draws_nothing() -> None:
    d = Disturbance(NoiseConfig(disturbance_torque_nm=(0.0, 0.0, 0.0)), 0.004, _rng())
    assert not d.on and d.step() == (0.0, 0.0, 0.0)
