"""uamflight_sim.plant.hardware's estimate and bus models (pure): delays, current LSB, attitude errors."""

from __future__ import annotations

import math

import pytest

from uamflight.model.frames import euler_to_quat, matrix_to_euler, quat_to_matrix
from uamflight_sim.plant.hardware import (
    DEG,
    AttitudeErrors,
    DelayLine,
    PositionDelay,
    quantize,
    yaw_of,
)
from uamflight_sim.scenario.hardware import HardwareConfig


def quat_to_euler(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    return matrix_to_euler(quat_to_matrix(q))  # the app's convention: an independent check of euler_to_quat


def test_delay_line_hands_out_the_sample_latency_old() -> None:
    d = DelayLine[int](0.04)
    out = [d.push(k * 0.01, k) for k in range(10)]
    assert out[:5] == [0, 0, 0, 0, 0]
    assert out[5:] == [1, 2, 3, 4, 5]
    assert [DelayLine[int](0.0).push(k * 0.01, k) for k in range(3)] == [0, 1, 2]


def test_position_delay_interpolates() -> None:
    d = PositionDelay(0.015)
    outs = [d.push(k * 0.02, (k * 0.02, 0.0, -1.0)) for k in range(5)]
    assert outs[0] == (0.0, 0.0, -1.0)
    for k in range(1, 5):
        assert outs[k][0] == pytest.approx(k * 0.02 - 0.015)
    d.reset()
    assert d.push(1.0, (5.0, 5.0, 5.0)) == (5.0, 5.0, 5.0)


def test_current_lsb() -> None:
    assert quantize(0.0104, 0.0065) == pytest.approx(0.013)
    assert quantize(-0.004, 0.0065) == pytest.approx(-0.0065)
    assert quantize(0.0104, 0.0) == 0.0104


def test_level_bias_tilts_the_estimate_in_body_roll_and_pitch() -> None:
    err = AttitudeErrors(HardwareConfig(level_bias_deg=(0.5, -0.3)))
    q = err.apply(euler_to_quat(0.0, 0.0, 0.7))
    roll, pitch, yaw = quat_to_euler(q)
    assert roll == pytest.approx(0.5 * DEG, abs=1e-9)
    assert pitch == pytest.approx(-0.3 * DEG, abs=1e-9)
    assert yaw == pytest.approx(0.7, abs=1e-6)


def test_mocap_misalignment_enters_through_yaw_only() -> None:
    err = AttitudeErrors(HardwareConfig(mocap_misalignment_deg=(1.0, 1.0, 2.0)))
    level = euler_to_quat(0.0, 0.0, 0.3)
    err.mocap_sample(level)
    q = err.apply(level)
    roll, pitch, yaw = quat_to_euler(q)
    assert roll == pytest.approx(0.0, abs=1e-12) and pitch == pytest.approx(0.0, abs=1e-12)
    assert (yaw - 0.3) / DEG == pytest.approx(2.0, abs=0.02)  # level body: the rigid body's yaw offset
    tilted = euler_to_quat(20.0 * DEG, 0.0, 0.3)
    err.mocap_sample(tilted)  # the yaw offset is the mocap's, refreshed at its rate
    r2, _, y2 = quat_to_euler(err.apply(tilted))
    assert r2 == pytest.approx(20.0 * DEG, abs=1e-9)  # the IMU's roll is kept
    assert abs((y2 - 0.3) / DEG - 2.0) > 0.1  # tilted: roll/pitch misalignment couples into yaw
    assert yaw_of(level) == pytest.approx(0.3)


def test_no_errors_is_the_identity() -> None:
    q = euler_to_quat(0.1, -0.2, 1.0)
    assert AttitudeErrors(HardwareConfig()).apply(q) is q
    assert math.isclose(sum(c * c for c in q), 1.0)
