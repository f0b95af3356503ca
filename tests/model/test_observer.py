"""Momentum observer against a closed-loop rigid-body plant (tests/model/uam_plant.py), and its replay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from uam_plant import Plant, arm_com_and_momentum, run_observer

from uamflight.config import ObserverConfig, load_mission, load_vehicle
from uamflight.model.arm import chain_point_and_velocity, forward_kinematics, jacobian, link_points
from uamflight.model.contact import ContactDetector
from uamflight.model.observer import MomentumObserver, replay

VEHICLE = load_vehicle()
MISSION = load_mission()
DT_OBS_S = 1.0 / 250.0


def _cfg(gain: float = 10.0, lag: bool = True, arms: bool = False) -> ObserverConfig:
    base = MISSION.observer
    return base.model_copy(
        update={
            "gain_rad_s": gain,
            "arm_compensation": arms,
            "motor_lag": base.motor_lag.model_copy(update={"enabled": lag}),
        }
    )


def _step(t_on: float, tau: tuple[float, float, float]):  # type: ignore[no-untyped-def]
    return lambda t: tau if t >= t_on - 1e-9 else (0.0, 0.0, 0.0)


def _crossing_time(t: np.ndarray, x: np.ndarray, level: float) -> float:
    i = int(np.argmax(x >= level))
    assert x[i] >= level and i > 0
    return float(t[i - 1] + (level - x[i - 1]) / (x[i] - x[i - 1]) * (t[i] - t[i - 1]))


@pytest.fixture(scope="module")
def step_run():  # type: ignore[no-untyped-def]
    return Plant(VEHICLE).run(1.5, tau_ext=_step(0.5, (1.0, 0.0, 0.0)))


def test_step_reaches_63_percent_in_one_time_constant(step_run) -> None:  # type: ignore[no-untyped-def]
    s = step_run
    r = run_observer(MomentumObserver.from_config(VEHICLE, _cfg()), s)
    t63 = _crossing_time(s.t_s, r[:, 0], 0.632) - 0.5
    print(f"63 % after {t63 * 1000:.1f} ms (1/K = 100 ms)")
    assert abs(t63 - 0.1) <= 0.01
    settled = r[s.t_s >= 0.5 + 5 / 10.0, 0]
    assert settled.size > 20
    assert np.all(np.abs(settled - 1.0) <= 0.02)
    assert np.max(np.abs(r[s.t_s < 0.5])) < 1e-6  # nothing before the step
    assert np.max(np.abs(r[:, 1:])) < 1e-6  # a roll torque stays on the roll axis


@pytest.mark.parametrize("tau_nm", [0.6, 1.0, 2.0])
def test_detection_delay_matches_first_order_law(tau_nm: float) -> None:
    s = Plant(VEHICLE).run(1.2, tau_ext=_step(0.4, (tau_nm, 0.0, 0.0)))
    det_cfg = MISSION.detector.model_copy(update={"min_duration_s": 0.0})
    for gain in (5.0, 10.0, 20.0):
        obs = MomentumObserver.from_config(VEHICLE, _cfg(gain))
        det = ContactDetector(det_cfg)
        det.arm(0.0)
        events = []
        for i, t in enumerate(s.t_s):
            obs.set_motors(float(t), tuple(float(v) for v in s.u[i]))
            ev = det.update(float(t), obs.update(float(t), *(float(v) for v in s.omega_rad_s[i])))
            if ev is not None:
                events.append(ev)
        assert len(events) == 1
        delay = events[0].onset_t_s - 0.4
        expected = -math.log(1.0 - det_cfg.threshold_nm / tau_nm) / gain
        print(f"tau {tau_nm} K {gain}: delay {delay * 1000:.1f} ms, law {expected * 1000:.1f} ms")
        # Sampling delays the onset by up to one period; the held motor command (the latest one stands
        # for the whole interval while the attitude loop already counters the push) makes the
        # estimate lead by a few ms. Either way: within one sample period of the law.
        assert abs(delay - expected) <= DT_OBS_S + 1e-9


def test_roll_manoeuvre_false_peak_needs_the_motor_lag_model() -> None:
    s = Plant(VEHICLE, motor_tau_s=0.04).run(3.0, roll_sp=lambda t: math.radians(15.0) if t >= 0.5 else 0.0)
    assert math.degrees(float(np.max(s.roll_rad))) > 14.0  # the manoeuvre really happened
    with_lag = np.max(np.abs(run_observer(MomentumObserver.from_config(VEHICLE, _cfg(lag=True)), s)))
    without = np.max(np.abs(run_observer(MomentumObserver.from_config(VEHICLE, _cfg(lag=False)), s)))
    print(
        f"15 deg roll, no contact: peak |tau_hat| {with_lag:.3f} N m with the lag model, "
        f"{without:.3f} without"
    )
    threshold = MISSION.detector.threshold_nm
    assert with_lag < 0.25 * threshold
    assert without > 0.25 * threshold
    assert without > 5.0 * with_lag


def _swinging_right_arm(t: float):  # type: ignore[no-untyped-def]
    q_r = (1.0472 + 0.5 * math.sin(2.0 * t), 0.3 * math.sin(1.5 * t), 1.6 - 0.4 * math.sin(2.0 * t))
    qd_r = (1.0 * math.cos(2.0 * t), 0.45 * math.cos(1.5 * t), -0.8 * math.cos(2.0 * t))
    return q_r, qd_r, (-1.0472, 0.0, -1.6), (0.0, 0.0, 0.0)


def test_arm_compensation_removes_com_shift_and_arm_momentum() -> None:
    s = Plant(VEHICLE, arm_traj=_swinging_right_arm).run(3.0)
    comp = run_observer(MomentumObserver.from_config(VEHICLE, _cfg(arms=True)), s, with_arms=True)
    raw = run_observer(MomentumObserver.from_config(VEHICLE, _cfg(arms=False)), s)
    late = s.t_s > 0.5  # after the initial transient of an observer started mid-swing
    peak_comp = float(np.max(np.abs(comp[late])))
    peak_raw = float(np.max(np.abs(raw[late])))
    print(f"swinging arm, no contact: peak {peak_comp:.4f} N m compensated, {peak_raw:.3f} N m without")
    assert peak_raw > MISSION.detector.threshold_nm  # uncompensated, this swing would trigger the detector
    assert peak_comp < 0.05 * peak_raw


def test_arm_terms_match_independent_kinematics() -> None:
    rng = np.random.default_rng(3)
    arm = VEHICLE.arms["right"]
    for _ in range(20):
        q = tuple(rng.uniform(-1.5, 1.5, 3))
        qd = tuple(rng.uniform(-1.0, 1.0, 3))
        p, v = chain_point_and_velocity(q, qd, *arm.link_lengths_m)  # type: ignore[arg-type]
        np.testing.assert_allclose(p, forward_kinematics(q, arm), atol=1e-12)  # type: ignore[arg-type]
        np.testing.assert_allclose(v, jacobian(q, arm) @ np.asarray(qd), atol=1e-12)  # type: ignore[arg-type]
        pts = link_points(q, arm)  # type: ignore[arg-type]
        assert math.isclose(float(np.linalg.norm(pts[0])), arm.link_lengths_m[0], rel_tol=1e-12)
        assert math.isclose(float(np.linalg.norm(pts[1] - pts[0])), arm.link_lengths_m[1], rel_tol=1e-12)
        assert math.isclose(float(np.linalg.norm(pts[2] - pts[1])), arm.link_lengths_m[2], rel_tol=1e-12)
    # The observer's unrolled arm terms against the plant's re-derivation (c and h).
    obs = MomentumObserver.from_config(VEHICLE, _cfg(arms=True))
    q_r, qd_r, q_l, qd_l = _swinging_right_arm(0.3)
    obs.set_arms(0.0, q_r, qd_r, q_l, qd_l)
    c, h = arm_com_and_momentum(VEHICLE, q_r, qd_r, q_l, qd_l)
    np.testing.assert_allclose(obs._c, c, atol=1e-14)
    np.testing.assert_allclose(obs._h, h, atol=1e-14)


def test_bias_calibration_removes_a_constant_offset() -> None:
    # A constant 0.3 N m disturbance stands in for the hover bias (CoM offset, model error).
    s = Plant(VEHICLE).run(2.5, tau_ext=lambda t: (0.3, -0.1, 0.05))
    obs = MomentumObserver.from_config(VEHICLE, _cfg())
    out = []
    for i, t in enumerate(s.t_s):
        if math.isclose(t, 1.0, abs_tol=1e-9):
            obs.begin_bias()
        obs.set_motors(float(t), tuple(float(v) for v in s.u[i]))
        out.append(obs.update(float(t), *(float(v) for v in s.omega_rad_s[i])))
        if math.isclose(t, 2.2, abs_tol=1e-9):
            bias = obs.end_bias()
    np.testing.assert_allclose(bias, (0.3, -0.1, 0.05), atol=1e-3)
    assert obs.bias == bias
    np.testing.assert_allclose(out[-1], (0.0, 0.0, 0.0), atol=1e-3)
    assert abs(out[int(0.9 / DT_OBS_S)][0] - 0.3) < 1e-3  # before calibration the offset shows


def test_residual_noise_from_gyro_noise_is_K_I_sigma() -> None:
    # White gyro noise sigma gives tau_hat std ~ K I sigma for K dt << 1: 0.033 rad/s (the real log's
    # sample noise) -> 0.024 N m in roll, below the 0.05 N m real hover residual used in test_contact.
    n = 200_000
    rng = np.random.default_rng(0)
    sigma = 0.033
    t = np.arange(n) * DT_OBS_S
    w = rng.normal(0.0, sigma, (n, 3))
    u = np.full((n, 4), 0.5)
    r = replay(VEHICLE, _cfg(), t, w, u)[1000:]
    expected = 10.0 * np.diag(np.asarray(VEHICLE.inertia_kg_m2)) * sigma
    np.testing.assert_allclose(r.std(axis=0), expected, rtol=0.05)


def _random_sequence(seed: int, n: int = 1500):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.002, 0.008, n))
    t[rng.integers(1, n, 5)] -= 0.01  # out-of-order samples (skipped)
    t[n // 2 :] += 0.3  # a gap longer than max_gap_s
    w = rng.normal(0.0, 0.3, (n, 3))
    w[rng.integers(0, n, 3)] = np.nan  # garbled gyro samples (skipped)
    held = np.repeat(np.arange(n // 3 + 1), 3)[:n]
    u = rng.uniform(-0.1, 1.1, (n // 3 + 1, 4))[held]  # includes saturation at both ends
    arms = (
        rng.uniform(-1.0, 1.0, (n, 3)) + np.array([1.0, 0.0, 1.6]),
        rng.normal(0.0, 0.5, (n, 3)),
        rng.uniform(-1.0, 1.0, (n, 3)) + np.array([-1.0, 0.0, -1.6]),
        rng.normal(0.0, 0.5, (n, 3)),
    )
    return t, w, u, arms


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), lag=st.booleans(), quad=st.booleans())
def test_scalar_and_replay_agree(seed: int, lag: bool, quad: bool) -> None:
    vehicle = VEHICLE
    if quad:
        vehicle = VEHICLE.model_copy(
            update={"thrust": VEHICLE.thrust.model_copy(update={"kind": "quadratic"})}
        )
    cfg = _cfg(gain=float(np.random.default_rng(seed).uniform(2.0, 50.0)), lag=lag, arms=True)
    t, w, u, arms = _random_sequence(seed)
    obs = MomentumObserver.from_config(vehicle, cfg)
    scalar = np.zeros((len(t), 3))
    for i in range(len(t)):
        obs.set_motors(float(t[i]), tuple(float(v) for v in u[i]))
        obs.set_arms(float(t[i]), *(tuple(float(v) for v in a[i]) for a in arms))
        scalar[i] = obs.update(float(t[i]), *(float(v) for v in w[i]))
    vec = replay(vehicle, cfg, t, w, u, arms)
    assert np.max(np.abs(scalar)) > 0.1  # a real signal, not two zeros agreeing
    np.testing.assert_allclose(vec, scalar, rtol=0, atol=1e-9)


def test_first_update_only_initialises_and_bad_samples_are_skipped() -> None:
    obs = MomentumObserver.from_config(VEHICLE, _cfg())
    obs.set_motors(0.0, (0.5, 0.5, 0.5, 0.5))
    assert obs.update(0.0, 1.0, 2.0, 3.0) == (0.0, 0.0, 0.0)
    first = obs.update(0.004, 1.0, 2.0, 3.5)
    assert first != (0.0, 0.0, 0.0)
    assert obs.update(0.004, 9.0, 9.0, 9.0) == first  # duplicate timestamp
    assert obs.update(0.008, math.nan, 0.0, 0.0) == first
    assert obs.tau_hat == first
    with pytest.raises(ValueError, match="motor commands"):
        obs.set_motors(0.0, (0.5, 0.5))
    obs.reset()
    assert obs.update(1.0, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
