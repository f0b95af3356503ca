"""uamflight_sim.plant.motors on its own (no PyBullet): the first-order motor lag, the command limits, the
wrench."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import VehicleConfig
from uamflight.model.rotors import allocation_matrix, rotor_axes
from uamflight_sim.plant.motors import RotorModel

DT = 0.002
ZERO_COM = (0.0, 0.0, 0.0)


def _thrust_after(model: RotorModel, u: float, n: int) -> float:
    for _ in range(n):
        model.step([u] * model.n)
    return model.thrust_n[0]


def test_the_lag_reaches_63_percent_after_one_time_constant(vehicle: VehicleConfig) -> None:
    tau = 0.05
    m = RotorModel(vehicle, DT, ZERO_COM, time_constant_s=tau)
    full = vehicle.thrust.thrust_per_command_n  # linear model: thrust = k * state
    n = round(tau / DT)
    assert _thrust_after(m, 1.0, n) == pytest.approx(full * (1.0 - math.exp(-1.0)), rel=1e-9)
    # Exact discretization: any number of steps lands on the continuous response.
    assert _thrust_after(m, 1.0, 3 * n) == pytest.approx(full * (1.0 - math.exp(-4.0)), rel=1e-9)


def test_zero_time_constant_follows_at_once_and_commands_are_clipped(vehicle: VehicleConfig) -> None:
    m = RotorModel(vehicle, DT, ZERO_COM, time_constant_s=0.0)
    k = vehicle.thrust.thrust_per_command_n
    m.step([0.3, 2.0, -1.0, 1.0][: m.n] + [0.3] * (m.n - 4))
    assert m.thrust_n[:4] == pytest.approx([0.3 * k, k, 0.0, k])


def test_thrust_scale_scales_the_thrust(vehicle: VehicleConfig) -> None:
    a = RotorModel(vehicle, DT, ZERO_COM, thrust_scale=1.0, time_constant_s=0.0)
    b = RotorModel(vehicle, DT, ZERO_COM, thrust_scale=0.9, time_constant_s=0.0)
    a.step([0.5] * a.n)
    b.step([0.5] * b.n)
    assert b.thrust_n == pytest.approx([0.9 * t for t in a.thrust_n])


def test_the_wrench_is_the_allocation_matrix_times_the_thrusts(vehicle: VehicleConfig) -> None:
    com = (0.01, -0.02, 0.03)
    m = RotorModel(vehicle, DT, com, time_constant_s=0.0)
    u = [0.4 + 0.05 * i for i in range(m.n)]
    wrench = m.step(u)
    expected = allocation_matrix(vehicle, com_body_m=np.asarray(com)) @ np.asarray(m.thrust_n)
    assert wrench == pytest.approx(tuple(expected), abs=1e-12)
    # Equal commands: each rotor pushes k u along its (canted) axis; the vertical force is their sum.
    f = m.step([0.5] * m.n)
    k = vehicle.thrust.thrust_per_command_n
    assert f[2] == pytest.approx(sum(0.5 * k * float(a[2]) for a in rotor_axes(vehicle)), rel=1e-12)
    assert f[2] < 0.0  # up


def test_reset_stops_the_motors(vehicle: VehicleConfig) -> None:
    m = RotorModel(vehicle, DT, ZERO_COM)
    m.step([1.0] * m.n)
    m.reset()
    assert m.state == [0.0] * m.n and m.thrust_n == [0.0] * m.n


def test_the_quadratic_model_squares_the_lagged_speed(vehicle: VehicleConfig) -> None:
    thrust = vehicle.thrust.model_copy(
        update={"kind": "quadratic", "kf_n_s2_rad2": 2e-5, "max_rotor_speed_rad_s": 1000.0}
    )
    quad = vehicle.model_copy(update={"thrust": thrust})
    m = RotorModel(quad, DT, ZERO_COM, time_constant_s=0.0)
    m.step([0.5] * m.n)
    assert m.thrust_n[0] == pytest.approx(2e-5 * 1000.0**2 * 0.25)
