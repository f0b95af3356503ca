"""Allocation matrix: geometry by hand, pseudo-inverse on the controllable subspace, thrust model."""

from __future__ import annotations

import math

import numpy as np

from uamflight.config import load_vehicle
from uamflight.model import rotors

VEHICLE = load_vehicle()


def test_allocation_identity_on_controllable_subspace() -> None:
    N = rotors.allocation_matrix(VEHICLE)
    assert N.shape == (6, 4)
    P = N @ np.linalg.pinv(N)
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = N @ rng.uniform(0, 20, 4)  # any wrench the rotors can produce
        np.testing.assert_allclose(P @ v, v, atol=1e-9)
    C = rotors.controllable_rows(VEHICLE)
    np.testing.assert_allclose(C @ rotors.mixer(VEHICLE), np.eye(4), atol=1e-9)


def test_moments_match_hand_computation() -> None:
    # Rotor 0 alone (front-right, ccw, 5 deg tilt), 10 N.
    f = np.array([10.0, 0.0, 0.0, 0.0])
    M = rotors.allocation_matrix(VEHICLE)[3:] @ f
    x, y, t, km = 0.231, 0.184, math.radians(5.0), 0.012
    r = math.hypot(x, y)
    a = np.array([math.sin(t) * -y / r, math.sin(t) * x / r, -math.cos(t)])  # ccw: tilt adds +yaw
    expected = 10.0 * (np.cross([x, y, 0.0], a) - km * a)
    np.testing.assert_allclose(M, expected, atol=1e-12)
    # Signs a pilot expects in FRD: a front-right rotor rolls left (-x), pitches up (+y), ccw yaws right (+z).
    assert M[0] < 0 and M[1] > 0 and M[2] > 0
    # Roll: lever -y f cos t, plus the drag torque's share along x of the tilted axis.
    assert math.isclose(M[0], 10 * (-y * math.cos(t) + km * math.sin(t) * y / r), rel_tol=1e-12)
    assert math.isclose(M[2], 10 * (math.sin(t) * r + km * math.cos(t)), rel_tol=1e-12)


def test_hover_commands_give_zero_moment_and_weight() -> None:
    m = VEHICLE.total_mass_kg
    wrench = np.array([m * 9.81, 0.0, 0.0, 0.0])
    f = rotors.mixer(VEHICLE) @ wrench
    u = rotors.command_from_thrust(f, VEHICLE.thrust)
    assert np.allclose(u, u[0], atol=1e-9)  # symmetric vehicle: equal commands
    assert 0.45 < u[0] < 0.55  # hover near MPC_THR_HOVER 0.5 of the real log
    np.testing.assert_allclose(rotors.moments_from_commands(u, VEHICLE), 0.0, atol=1e-9)


def test_thrust_model_round_trip_and_saturation() -> None:
    for kind in ("linear", "quadratic"):
        model = VEHICLE.thrust.model_copy(update={"kind": kind})
        u = np.linspace(0, 1, 11)
        np.testing.assert_allclose(
            rotors.command_from_thrust(rotors.thrust_from_command(u, model), model), u, atol=1e-12
        )
        assert rotors.thrust_from_command(1.5, model) == rotors.thrust_from_command(1.0, model)
        assert rotors.thrust_from_command(-0.2, model) == 0.0
    assert math.isclose(rotors.max_thrust_n(VEHICLE.thrust), 21.0)


def test_thrust_to_weight_is_two() -> None:
    tw = 4 * rotors.max_thrust_n(VEHICLE.thrust) / (VEHICLE.total_mass_kg * 9.81)
    assert 1.9 < tw < 2.1
