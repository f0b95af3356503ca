"""The telemetry of the PX4-like autopilot (uamflight_sim.wire.mavlink.link): one pure encoder per MAVLink
message.

`Px4Link` freezes what PX4 would publish into an `AutopilotSnapshot` (the autopilot's *estimate*,
never ground truth) and sends what an encoder builds from it: `ENCODERS[msg_id](snap, mav)` returns
the pymavlink message, so every message can be checked without a socket. The sample streams
(HIGHRES_IMU per gyro sample, the motor outputs per motor sample) have their own encoders below.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mav

from uamflight.backends.px4_modes import (
    PX4_MAIN_AUTO,
    PX4_MAIN_OFFBOARD,
    PX4_SUB_LAND,
    PX4_SUB_LOITER,
    PX4_SUB_TAKEOFF,
    px4_custom_mode,
)
from uamflight_sim.px4.modes import Mode

Vec3 = tuple[float, float, float]
HOME_LAT_E7, HOME_LON_E7 = 519_990_000, 43_750_000  # only for HOME_POSITION's global fields (Delft)
PWM_MIN_US, PWM_MAX_US, PWM_DISARMED_US = 1000.0, 2000.0, 900.0
_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)

CUSTOM_MODE: dict[Mode, int] = {
    "disarmed": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),
    "hold": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),
    "failsafe": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),  # COM_OBL_RC_ACT hold, then land
    "takeoff": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_TAKEOFF),
    "land": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LAND),
    "offboard": px4_custom_mode(PX4_MAIN_OFFBOARD),
}


@dataclass(frozen=True, slots=True)
class AutopilotSnapshot:
    """What the simulated PX4 publishes at one instant (its estimate and state, NED / FRD)."""

    t_s: float  # the autopilot's boot time (= sim time)
    est_t_s: float  # when the position estimate was last updated
    mode: Mode
    armed: bool
    landed: bool
    failsafe: bool  # a failsafe was entered and not yet left by a command (HEARTBEAT CRITICAL)
    q_wxyz: tuple[float, float, float, float]
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    home_ned_m: Vec3
    gyro_rad_s: Vec3  # the last gyro sample
    battery_v: float


def specific_force_body(acc: Sequence[float], q: tuple[float, float, float, float]) -> Vec3:
    """What an accelerometer reads (body FRD) [m/s^2]: R^T (a - g)."""
    ax, ay, az = acc
    w, x, y, z = q
    fx, fy, fz = ax, ay, az - 9.80665  # NED: specific force = a - g
    # Rotate NED -> body with the conjugate quaternion.
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
    r10, r11, r12 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
    r20, r21, r22 = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
    return (
        r00 * fx + r01 * fy + r02 * fz,
        r10 * fx + r11 * fy + r12 * fz,
        r20 * fx + r21 * fy + r22 * fz,
    )


def _ms(t_s: float) -> int:
    return round(t_s * 1e3)


def _heartbeat(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
    status = mav.MAV_STATE_ACTIVE if s.armed else mav.MAV_STATE_STANDBY
    if s.armed and s.failsafe:
        status = mav.MAV_STATE_CRITICAL  # PX4 reports a failsafe this way
    return m.heartbeat_encode(
        mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, CUSTOM_MODE[s.mode], status
    )


def _sys_status(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    return m.sys_status_encode(
        _SENSORS, _SENSORS, _SENSORS, 200, round(s.battery_v * 1000), 1000, 90, 0, 0, 0, 0, 0, 0
    )


def _extended_sys_state(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    if s.landed:
        landed = mav.MAV_LANDED_STATE_ON_GROUND
    elif s.mode == "takeoff":
        landed = mav.MAV_LANDED_STATE_TAKEOFF
    elif s.mode == "land":
        landed = mav.MAV_LANDED_STATE_LANDING
    else:
        landed = mav.MAV_LANDED_STATE_IN_AIR
    return m.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, landed)


def _attitude(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    w, x, y, z = s.q_wxyz
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return m.attitude_encode(_ms(s.t_s), roll, pitch, yaw, *s.gyro_rad_s)


def _attitude_quaternion(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    w, x, y, z = s.q_wxyz
    return m.attitude_quaternion_encode(_ms(s.t_s), w, x, y, z, *s.gyro_rad_s)


def _local_position_ned(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    return m.local_position_ned_encode(_ms(s.est_t_s), *s.pos_ned_m, *s.vel_ned_m_s)


def _home_position(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    hx, hy, hz = s.home_ned_m
    return m.home_position_encode(
        HOME_LAT_E7, HOME_LON_E7, round(-hz * 1000), hx, hy, hz, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
        round(s.t_s * 1e6),
    )  # fmt: skip


def _battery_status(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    cells = [4200] * 6 + [65535] * 4
    return m.battery_status_encode(
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells, 1000, -1, -1, 90
    )


def _autopilot_version(s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    caps = (
        mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    )
    return m.autopilot_version_encode(
        caps, (1 << 24) | (15 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1
    )


Encoder = Callable[[AutopilotSnapshot, mav.MAVLink], Any]
#: The periodic and requestable messages (REQUEST_MESSAGE of any other id is UNSUPPORTED).
ENCODERS: dict[int, Encoder] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    mav.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    mav.MAVLINK_MSG_ID_ATTITUDE: _attitude,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attitude_quaternion,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position_ned,
    mav.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
}


# --- the sample streams ----------------------------------------------------------------------------------
def highres_imu(t_s: float, s: AutopilotSnapshot, m: mav.MAVLink) -> Any:
    """HIGHRES_IMU of the gyro sample at t_s (in `s.gyro_rad_s`), the accelerometer from the estimate."""
    fx, fy, fz = specific_force_body(s.acc_ned_m_s2, s.q_wxyz)
    g = s.gyro_rad_s
    return m.highres_imu_encode(
        round(t_s * 1e6), fx, fy, fz, g[0], g[1], g[2], 0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 35.0, 0x3F
    )


def pwm_outputs_us(u: Sequence[float], armed: bool) -> list[float]:
    """PX4's PWM outputs of actuator_motors u (0..1): linear 1000..2000 us, 900 us disarmed, whole us."""
    if not armed:
        return [PWM_DISARMED_US for _ in u]
    span = PWM_MAX_US - PWM_MIN_US
    return [float(round(PWM_MIN_US + span * min(1.0, max(0.0, x)))) for x in u]


def actuator_output_status(t_s: float, pwm_us: Sequence[float], m: mav.MAVLink) -> Any:
    pwm = list(pwm_us)
    return m.actuator_output_status_encode(round(t_s * 1e6), len(pwm), pwm + [0.0] * (32 - len(pwm)))


def servo_output_raw(t_s: float, pwm_us: Sequence[float], m: mav.MAVLink) -> Any:
    s = [int(v) for v in pwm_us[:16]] + [0] * (16 - min(16, len(pwm_us)))
    return m.servo_output_raw_encode(round(t_s * 1e6) & 0xFFFFFFFF, 0, *s)


__all__ = [
    "CUSTOM_MODE",
    "ENCODERS",
    "AutopilotSnapshot",
    "actuator_output_status",
    "highres_imu",
    "pwm_outputs_us",
    "servo_output_raw",
    "specific_force_body",
]
