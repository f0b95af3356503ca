"""uamflight_sim.wire.mavlink.streams without a socket: each encoder's bytes, decoded by pymavlink, carry the
snapshot.

The HEARTBEAT's mode is decoded by the client's own decoder (backends.mavsdk.streams.px4_mode), so the
simulated PX4 and the drone's MAVSDK backend are checked against each other through px4_modes.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, get_args

import pytest
from pymavlink.dialects.v20 import common as mav

from uamflight.backends.mavsdk.conversions import px4_mode
from uamflight.model.frames import euler_to_quat
from uamflight_sim.px4.modes import Mode
from uamflight_sim.wire.mavlink.link import _SAMPLE_STREAMS, DEFAULT_INTERVAL_S
from uamflight_sim.wire.mavlink.streams import (
    ENCODERS,
    HOME_LAT_E7,
    AutopilotSnapshot,
    actuator_output_status,
    highres_imu,
    pwm_outputs_us,
    servo_output_raw,
)

ROLL, PITCH, YAW = 0.1, -0.2, 0.7


SNAP = AutopilotSnapshot(
    t_s=12.3456,
    est_t_s=12.34,
    mode="offboard",
    armed=True,
    landed=False,
    failsafe=False,
    q_wxyz=euler_to_quat(ROLL, PITCH, YAW),
    pos_ned_m=(1.0, -2.0, -1.5),
    vel_ned_m_s=(0.1, 0.2, -0.3),
    acc_ned_m_s2=(0.0, 0.0, 0.0),
    home_ned_m=(0.5, 0.25, -0.1),
    gyro_rad_s=(0.01, -0.02, 0.03),
    battery_v=24.6,
)


def _roundtrip(msg: Any) -> Any:
    """The message as a receiver sees it: packed by a 1/1 sender, parsed by a fresh pymavlink parser."""
    sender = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    data = msg.pack(sender)
    rx = mav.MAVLink(None)
    out = rx.parse_buffer(data)
    assert out is not None and len(out) == 1
    m = out[0]
    assert m.get_srcSystem() == 1 and m.get_srcComponent() == 1
    return m


def _encode(msg_id: int, snap: AutopilotSnapshot = SNAP) -> Any:
    m = _roundtrip(ENCODERS[msg_id](snap, mav.MAVLink(None, srcSystem=1, srcComponent=1)))
    assert m.get_msgId() == msg_id
    return m


def test_every_periodic_stream_has_an_encoder_and_sample_streams_do_not() -> None:
    periodic = {k for k in DEFAULT_INTERVAL_S if k not in _SAMPLE_STREAMS}
    assert set(ENCODERS) == periodic | {mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION}


@pytest.mark.parametrize("mode", get_args(Mode))
def test_heartbeat_mode_decodes_on_the_client_as_the_same_mode(mode: Mode) -> None:
    armed = mode != "disarmed"
    snap = replace(SNAP, mode=mode, armed=armed, failsafe=mode == "failsafe")
    hb = _encode(mav.MAVLINK_MSG_ID_HEARTBEAT, snap)
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) == armed
    assert px4_mode(hb.custom_mode, armed, hb.system_status) == mode


def test_heartbeat_reports_a_latched_failsafe_as_critical_only_while_armed() -> None:
    hb = _encode(mav.MAVLINK_MSG_ID_HEARTBEAT, replace(SNAP, mode="hold", failsafe=True))
    assert hb.system_status == mav.MAV_STATE_CRITICAL
    hb = _encode(mav.MAVLINK_MSG_ID_HEARTBEAT, replace(SNAP, mode="hold"))
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    hb = _encode(mav.MAVLINK_MSG_ID_HEARTBEAT, replace(SNAP, mode="disarmed", armed=False, failsafe=True))
    assert hb.system_status == mav.MAV_STATE_STANDBY


def test_attitude_and_quaternion_carry_the_estimate_and_the_last_gyro() -> None:
    att = _encode(mav.MAVLINK_MSG_ID_ATTITUDE)
    assert att.time_boot_ms == round(SNAP.t_s * 1e3)
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((ROLL, PITCH, YAW), abs=1e-6)  # float32
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx(SNAP.gyro_rad_s, abs=1e-7)
    aq = _encode(mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION)
    assert (aq.q1, aq.q2, aq.q3, aq.q4) == pytest.approx(SNAP.q_wxyz, abs=1e-7)


def test_local_position_is_stamped_with_the_estimate_time() -> None:
    lp = _encode(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
    assert lp.time_boot_ms == round(SNAP.est_t_s * 1e3)
    assert (lp.x, lp.y, lp.z) == pytest.approx(SNAP.pos_ned_m, abs=1e-6)
    assert (lp.vx, lp.vy, lp.vz) == pytest.approx(SNAP.vel_ned_m_s, abs=1e-6)


def test_home_position_local_and_altitude() -> None:
    hp = _encode(mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert (hp.x, hp.y, hp.z) == pytest.approx(SNAP.home_ned_m, abs=1e-6)
    assert hp.altitude == round(-SNAP.home_ned_m[2] * 1000) and hp.latitude == HOME_LAT_E7
    assert hp.time_usec == round(SNAP.t_s * 1e6)


@pytest.mark.parametrize(
    ("mode", "landed", "state"),
    [
        ("hold", True, mav.MAV_LANDED_STATE_ON_GROUND),
        ("takeoff", False, mav.MAV_LANDED_STATE_TAKEOFF),
        ("land", False, mav.MAV_LANDED_STATE_LANDING),
        ("offboard", False, mav.MAV_LANDED_STATE_IN_AIR),
    ],
)
def test_extended_sys_state_landed_state(mode: Mode, landed: bool, state: int) -> None:
    es = _encode(mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, replace(SNAP, mode=mode, landed=landed))
    assert es.landed_state == state


def test_sys_status_voltage_in_millivolts() -> None:
    ss = _encode(mav.MAVLINK_MSG_ID_SYS_STATUS)
    assert ss.voltage_battery == 24600
    assert ss.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK


def test_autopilot_version_claims_mavlink2_and_local_ned_setpoints() -> None:
    av = _encode(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED


def test_highres_imu_level_reads_minus_g_and_the_sample() -> None:
    level = replace(SNAP, q_wxyz=(1.0, 0.0, 0.0, 0.0))
    imu = _roundtrip(highres_imu(3.25, level, mav.MAVLink(None)))
    assert imu.time_usec == 3_250_000  # the gyro sample's own time, not the snapshot's
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.0, 0.0, -9.80665), abs=1e-6)
    assert (imu.xgyro, imu.ygyro, imu.zgyro) == pytest.approx(SNAP.gyro_rad_s, abs=1e-7)
    # Rolled 90 deg right (right side down): the specific force, upward, is along body -y.
    rolled = replace(level, q_wxyz=(math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0))
    imu = _roundtrip(highres_imu(3.25, rolled, mav.MAVLink(None)))
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.0, -9.80665, 0.0), abs=1e-5)


def test_pwm_outputs_are_linear_whole_microseconds_and_900_disarmed() -> None:
    assert pwm_outputs_us((0.0, 0.5, 1.0, 1.7, -0.2, 0.12345), armed=True) == [
        1000.0, 1500.0, 2000.0, 2000.0, 1000.0, 1123.0,
    ]  # fmt: skip
    assert pwm_outputs_us((0.5, 0.5), armed=False) == [900.0, 900.0]


def test_motor_output_messages_carry_the_pwm_values() -> None:
    pwm = pwm_outputs_us((0.1, 0.2, 0.3, 0.4), armed=True)
    aos = _roundtrip(actuator_output_status(1.5, pwm, mav.MAVLink(None)))
    assert aos.time_usec == 1_500_000 and aos.active == 4
    assert list(aos.actuator[:4]) == pwm and set(aos.actuator[4:]) == {0.0}
    sor = _roundtrip(servo_output_raw(1.5, pwm, mav.MAVLink(None)))
    assert (sor.servo1_raw, sor.servo2_raw, sor.servo3_raw, sor.servo4_raw) == (1100, 1200, 1300, 1400)
    assert sor.servo5_raw == 0 and sor.time_usec == 1_500_000
