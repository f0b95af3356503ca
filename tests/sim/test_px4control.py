"""uamflight_sim.px4.control, PX4's cascade, as its own library (no PyBullet): position, attitude, rate,
allocation.

Expected values come from the parameters and the vehicle's geometry, like PX4's own gtests.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import VehicleConfig
from uamflight.model.rotors import controllable_rows, max_thrust_n
from uamflight_sim.px4.control import (
    Allocator,
    AttitudeControl,
    G,
    PositionControl,
    Px4Params,
    RateControl,
    dcm_z,
    thrust_to_attitude,
)

P = Px4Params()
ZERO = (0.0, 0.0, 0.0)


def _tilt(thr: tuple[float, float, float]) -> float:
    """Angle of a thrust vector from straight up (NED: up is -z)."""
    return math.acos(-thr[2] / math.sqrt(sum(c * c for c in thr)))


def _quat_axis(angle: float, axis: int) -> tuple[float, float, float, float]:
    q = [math.cos(angle / 2.0), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(angle / 2.0)
    return (q[0], q[1], q[2], q[3])


# --- position control ------------------------------------------------------------------------------------
def test_zero_error_gives_hover_thrust_straight_up_and_a_level_attitude() -> None:
    pc = PositionControl(P)
    pos = (1.0, -2.0, -1.5)
    thr = pc.update(0.02, pos, ZERO, ZERO, pos, ZERO, freeze_xy_int=False)
    assert thr == pytest.approx((0.0, 0.0, -P.thr_hover), abs=1e-12)
    q, coll = thrust_to_attitude(thr, 0.0)
    assert coll == pytest.approx(P.thr_hover)
    assert q == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert pc.vel_int == pytest.approx([0.0, 0.0, 0.0], abs=1e-15)  # nothing to integrate


def test_a_position_error_tilts_the_thrust_toward_it() -> None:
    pc = PositionControl(P)
    sp = (0.5, 0.0, -1.0)
    thr = pc.update(0.02, (0.0, 0.0, -1.0), ZERO, ZERO, sp, ZERO, freeze_xy_int=False)
    # P on position, then P on velocity: a_x = xy_vel_p * xy_p * 0.5; thrust tilts by atan(a_x / g).
    a_x = P.xy_vel_p * P.xy_p * 0.5
    assert thr[0] > 0.0 and thr[1] == pytest.approx(0.0, abs=1e-12)
    assert _tilt(thr) == pytest.approx(math.atan2(a_x, G), rel=1e-9)
    # The attitude setpoint puts the body z axis (down) along minus the thrust: nose down toward north.
    q, coll = thrust_to_attitude(thr, 0.0)
    n = math.sqrt(sum(c * c for c in thr))
    assert dcm_z(q) == pytest.approx(tuple(-c / n for c in thr), abs=1e-12)
    assert coll == pytest.approx(n)
    pitch = math.asin(2 * (q[0] * q[2] - q[3] * q[1]))
    assert pitch < 0.0  # FRD: negative pitch is nose down


def test_a_large_error_stays_within_the_tilt_and_thrust_limits() -> None:
    pc = PositionControl(P)
    for sp in ((100.0, 0.0, -1.0), (0.0, -100.0, -50.0), (30.0, 30.0, 20.0)):
        pc.reset()
        thr = pc.update(0.02, (0.0, 0.0, -1.0), ZERO, ZERO, sp, ZERO, freeze_xy_int=False)
        assert _tilt(thr) <= P.tilt_max_rad + 1e-9
        assert math.sqrt(sum(c * c for c in thr)) <= P.thr_max + 1e-9
        assert -thr[2] >= P.thr_min - 1e-9  # never less than the minimum thrust upward


def test_the_vertical_velocity_setpoint_is_limited_up_and_down() -> None:
    # A velocity feed-forward past the limits gives the same thrust as the limit itself.
    def thr_for(vz_ff: float) -> tuple[float, float, float]:
        return PositionControl(P).update(0.02, ZERO, ZERO, ZERO, None, (0.0, 0.0, vz_ff), False)

    assert thr_for(-10.0 * P.z_vel_max_up) == thr_for(-P.z_vel_max_up)
    assert thr_for(10.0 * P.z_vel_max_dn) == thr_for(P.z_vel_max_dn)
    assert thr_for(-P.z_vel_max_up)[2] < -P.thr_hover < thr_for(P.z_vel_max_dn)[2]  # climb: more thrust


def test_the_velocity_integrator_removes_a_steady_thrust_deficit() -> None:
    # Sinking at a constant 0.1 m/s: the z integrator builds up thrust (ez < 0 in NED is "go up").
    pc = PositionControl(P)
    first = pc.update(0.02, ZERO, (0.0, 0.0, 0.1), ZERO, None, ZERO, False)[2]
    for _ in range(50):
        later = pc.update(0.02, ZERO, (0.0, 0.0, 0.1), ZERO, None, ZERO, False)[2]
    assert pc.vel_int[2] == pytest.approx(51 * -0.1 * P.z_vel_i * 0.02)
    assert later < first  # more upward thrust


def test_frozen_xy_integrator_does_not_grow() -> None:
    pc = PositionControl(P)
    for _ in range(10):
        pc.update(0.02, ZERO, (0.1, 0.0, 0.0), ZERO, None, ZERO, freeze_xy_int=True)
    assert pc.vel_int[0] == 0.0 and pc.vel_int[1] == 0.0


# --- attitude control --------------------------------------------------------------------------------------
def test_no_attitude_error_no_rate() -> None:
    q = _quat_axis(0.3, 2)
    assert AttitudeControl(P).update(q, q) == pytest.approx(ZERO, abs=1e-12)


@pytest.mark.parametrize(("axis", "gain"), [(0, P.roll_p), (1, P.pitch_p)])
def test_a_tilt_error_gives_the_p_rate_toward_it(axis: int, gain: float) -> None:
    err = 0.1
    rates = AttitudeControl(P).update((1.0, 0.0, 0.0, 0.0), _quat_axis(err, axis))
    # Quaternion P: rate = 2 sin(err / 2) * P (PX4 AttitudeControl).
    assert rates[axis] == pytest.approx(2.0 * math.sin(err / 2.0) * gain, rel=1e-9)
    assert [r for i, r in enumerate(rates) if i != axis] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_a_yaw_error_is_de_weighted_then_re_scaled() -> None:
    err = 0.1
    rz = AttitudeControl(P).update((1.0, 0.0, 0.0, 0.0), _quat_axis(err, 2))[2]
    yw = P.yaw_weight
    # The yaw error is shrunk by MC_YAW_WEIGHT, the gain is yaw_p / yaw_weight.
    assert rz == pytest.approx(2.0 * math.sin(yw * err / 2.0) * P.yaw_p / yw, rel=1e-9)


def test_rate_setpoints_saturate_at_the_rate_limits() -> None:
    rates = AttitudeControl(P).update((1.0, 0.0, 0.0, 0.0), _quat_axis(2.0, 0))
    assert rates[0] == pytest.approx(P.rate_max_rp)
    rates = AttitudeControl(P).update((1.0, 0.0, 0.0, 0.0), _quat_axis(-2.5, 2))
    assert rates[2] == pytest.approx(-P.rate_max_y)


# --- rate control -------------------------------------------------------------------------------------------
DT = 1.0 / 500.0


def test_rate_p_term_sign_and_size() -> None:
    rc = RateControl(P, DT)
    out = rc.update(ZERO, (1.0, -0.5, 0.2), integrate=False)
    kp, ks = P.rate_p, P.rate_gain_scale
    # Gyro at zero (its filter stays at zero), no integral yet: P only; yaw through its torque low-pass.
    assert out[0] == pytest.approx(ks[0] * kp[0] * 1.0)
    assert out[1] == pytest.approx(ks[1] * kp[1] * -0.5)
    a_yaw = 1.0 - math.exp(-2.0 * math.pi * P.yaw_tq_cutoff_hz * DT)
    assert out[2] == pytest.approx(a_yaw * ks[2] * kp[2] * 0.2)


def test_rate_integrator_grows_with_the_error_and_is_limited() -> None:
    rc = RateControl(P, DT)
    e = 0.5
    rc.update(ZERO, (e, 0.0, 0.0), integrate=True)
    f = 1.0 - (e / math.radians(400.0)) ** 2  # PX4's integrator gain roll-off for large errors
    assert rc.integ[0] == pytest.approx(f * P.rate_gain_scale[0] * P.rate_i[0] * e * DT)
    for _ in range(20000):
        rc.update(ZERO, (e, 0.0, 0.0), integrate=True)
    assert rc.integ[0] == pytest.approx(P.rate_int_lim[0])


def test_rate_d_term_opposes_a_rising_rate() -> None:
    with_d, without_d = RateControl(P, DT), RateControl(Px4Params(rate_d=ZERO), DT)
    for k in range(20):
        g = (0.02 * k, 0.0, 0.0)
        a = with_d.update(g, ZERO, integrate=False)
        b = without_d.update(g, ZERO, integrate=False)
    assert a[0] < b[0] < 0.0  # P says "slow down"; D, on the rising rate, says it harder


def test_yaw_integrator_stops_in_the_saturated_direction() -> None:
    rc = RateControl(P, DT)
    rc.update(ZERO, (0.0, 0.0, 1.0), integrate=True, yaw_sat=+1)
    assert rc.integ[2] == 0.0
    rc.update(ZERO, (0.0, 0.0, -1.0), integrate=True, yaw_sat=+1)
    assert rc.integ[2] < 0.0  # away from the saturation it integrates


def test_rate_output_is_clipped_to_unit_torque() -> None:
    out = RateControl(P, DT).update(ZERO, (100.0, -100.0, 0.0), integrate=False)
    assert out[:2] == (1.0, -1.0)


# --- allocation ---------------------------------------------------------------------------------------------
def _rotor_thrusts(alloc: Allocator, u: list[float], vehicle: VehicleConfig) -> np.ndarray:
    un = np.asarray(u)
    t_max = max_thrust_n(vehicle.thrust)
    return t_max * (un**2 if alloc.quadratic else un)


def test_collective_alone_gives_equal_motors_and_no_torque(vehicle: VehicleConfig) -> None:
    alloc = Allocator(vehicle)
    u = alloc.allocate(P.thr_hover, 0.0, 0.0, 0.0)
    assert u == pytest.approx([u[0]] * alloc.n)
    thrusts = _rotor_thrusts(alloc, u, vehicle)
    wrench = controllable_rows(vehicle) @ thrusts
    assert wrench[0] == pytest.approx(P.thr_hover * alloc.thrust_scale_n)
    assert wrench[1:] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)


@pytest.mark.parametrize("cmd", [(0.5, 0.1, 0.0, 0.0), (0.4, 0.0, -0.1, 0.05), (0.6, -0.05, 0.05, -0.1)])
def test_allocation_inverts_the_mixer(vehicle: VehicleConfig, cmd: tuple[float, ...]) -> None:
    thrust, tx, ty, tz = cmd
    alloc = Allocator(vehicle)
    u = alloc.allocate(thrust, tx, ty, tz)
    assert alloc.yaw_sat == 0 and all(0.0 <= v <= 1.0 for v in u)
    wrench = controllable_rows(vehicle) @ _rotor_thrusts(alloc, u, vehicle)
    sx, sy, sz = alloc.torque_scale_nm
    expected = [thrust * alloc.thrust_scale_n, tx * sx, ty * sy, tz * sz]
    assert wrench == pytest.approx(expected, abs=1e-9)


def test_a_saturating_yaw_demand_is_cut_and_flagged(vehicle: VehicleConfig) -> None:
    alloc = Allocator(vehicle)
    u = alloc.allocate(0.9, 0.0, 0.0, 1.0)
    assert all(0.0 <= v <= 1.0 for v in u)
    assert alloc.yaw_sat == 1
    wrench = controllable_rows(vehicle) @ _rotor_thrusts(alloc, u, vehicle)
    assert 0.0 < wrench[3] < alloc.torque_scale_nm[2]  # some yaw, less than asked
    assert wrench[0] == pytest.approx(0.9 * alloc.thrust_scale_n)  # thrust kept (higher priority)
    alloc.allocate(0.9, 0.0, 0.0, -1.0)
    assert alloc.yaw_sat == -1
