"""The plain-data parts of the MAVSDK backend: PX4 modes, PWM mapping, the autopilot time map."""

from __future__ import annotations

import math

import pytest

from uamflight.backends.mavsdk import AutopilotTime, MotorMapping, px4_mode


def test_px4_custom_modes_decode_like_mavsdk() -> None:
    assert px4_mode(393216, True, 4) == "offboard"
    assert px4_mode(33816576, True, 4) == "takeoff"
    assert px4_mode(50593792, True, 4) == "hold"
    assert px4_mode(100925440, True, 4) == "land"
    assert px4_mode(3 << 16, True, 4) == "unknown"  # POSCTL: not ours
    assert px4_mode(393216, False, 3) == "disarmed"
    # PX4 flies the failsafe action's mode and says CRITICAL
    assert px4_mode(50593792, True, 5) == "failsafe"
    assert px4_mode(100925440, True, 5) == "failsafe"


def test_pwm_maps_to_unit_range_in_rotor_order() -> None:
    m = MotorMapping()
    assert m.normalize([1000.0, 1500.0, 2000.0, 900.0, 0.0], 4) == (0.0, 0.5, 1.0, 0.0)
    assert math.isnan(m.normalize([math.nan, 1000, 1000, 1000], 4)[0])
    with pytest.raises(ValueError):
        m.normalize([1500.0, 1500.0], 4)


def test_autopilot_time_takes_the_fastest_delivery_and_never_stamps_the_future() -> None:
    tm = AutopilotTime(drift_s_per_s=0.0)
    # sample taken at autopilot 1.000 s arrives at app 101.010 (10 ms late), the next one only 2 ms late
    assert tm.to_app(1.000, 101.010) == pytest.approx(101.010)
    assert tm.to_app(1.004, 101.006) == pytest.approx(101.006)
    assert tm.offset_s == pytest.approx(100.002)
    # a late sample keeps the better offset: its time is where it was taken, before it arrived
    assert tm.to_app(1.008, 101.050) == pytest.approx(101.010)
    assert tm.to_autopilot(101.010) == pytest.approx(1.008)


def test_autopilot_time_follows_drift() -> None:
    tm = AutopilotTime(drift_s_per_s=1e-3)
    t_app = 0.0
    for k in range(2000):  # the autopilot clock runs 500 ppm slow; deliveries take 1 ms
        t_ap = k * 0.01 * (1 - 5e-4)
        t_app = k * 0.01 + 0.001
        stamped = tm.to_app(t_ap, t_app)
        assert stamped <= t_app + 1e-12
    assert t_app - stamped < 0.003  # tracks within a few ms, not the 10 ms of accumulated drift


def test_autopilot_time_starts_over_at_a_new_boot() -> None:
    """An autopilot reboot: its clock starts from zero. The old offset would stamp every later sample
    ~boot time in the past (and the store's in-order clamp would then pile them 1 us apart)."""
    tm = AutopilotTime(drift_s_per_s=0.0)
    for k in range(100):  # 1 s of 100 Hz samples, 2 ms late, at autopilot 60 s into its boot
        assert tm.to_app(60.0 + k * 0.01, 1000.002 + k * 0.01) == pytest.approx(1000.002 + k * 0.01)
    assert tm.boots == 0
    assert tm.to_app(60.985, 1000.997) == pytest.approx(1000.987)  # the streams cross by ms: no boot
    assert tm.boots == 0
    # 3 s later the new boot's first sample, taken 0.5 s after it booted
    assert tm.to_app(0.5, 1004.002) == pytest.approx(1004.002)
    assert tm.boots == 1
    assert tm.to_app(0.51, 1004.012) == pytest.approx(1004.012)
