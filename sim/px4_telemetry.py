"""The periodic telemetry of the PX4-like autopilot (sim.px4_mavlink): one encoder per MAVLink message.

Values come from the autopilot's *estimate* (what PX4 would publish), never from ground truth.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

if TYPE_CHECKING:
    from sim.px4_mavlink import Px4Link

PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 3, 4, 6
PX4_SUB_TAKEOFF, PX4_SUB_LOITER, PX4_SUB_LAND = 2, 3, 6
HOME_LAT_E7, HOME_LON_E7 = 519_990_000, 43_750_000  # only for HOME_POSITION's global fields (Delft)
_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


CUSTOM_MODE = {
    "disarmed": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),
    "hold": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),
    "failsafe": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LOITER),  # COM_OBL_RC_ACT hold, then land
    "takeoff": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_TAKEOFF),
    "land": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_LAND),
    "offboard": px4_custom_mode(PX4_MAIN_OFFBOARD),
}


def specific_force_body(acc: list[float], q: tuple[float, float, float, float]) -> tuple[float, float, float]:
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


def send_stream_message(link: Px4Link, msg_id: int) -> bool:
    """Encode and send one periodic/requested message from the autopilot's state; False if unknown."""
    ap, core, m = link.ap, link.core, link.mav
    t_ms = round(core.t_s * 1e3)
    if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if ap.armed else 0)
        status = mav.MAV_STATE_ACTIVE if ap.armed else mav.MAV_STATE_STANDBY
        if ap.armed and link.failsafe_latched:
            status = mav.MAV_STATE_CRITICAL  # PX4 reports a failsafe this way
        m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, CUSTOM_MODE[ap.mode], status)
    elif msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
        m.sys_status_send(
            _SENSORS, _SENSORS, _SENSORS, 200, round(link.battery_v * 1000), 1000, 90, 0, 0, 0, 0, 0, 0
        )
    elif msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        if ap.landed:
            landed = mav.MAV_LANDED_STATE_ON_GROUND
        elif ap.mode == "takeoff":
            landed = mav.MAV_LANDED_STATE_TAKEOFF
        elif ap.mode == "land":
            landed = mav.MAV_LANDED_STATE_LANDING
        else:
            landed = mav.MAV_LANDED_STATE_IN_AIR
        m.extended_sys_state_send(mav.MAV_VTOL_STATE_UNDEFINED, landed)
    elif msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
        w, x, y, z = ap.q
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        m.attitude_send(t_ms, roll, pitch, yaw, *link.last_gyro)
    elif msg_id == mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        w, x, y, z = ap.q
        m.attitude_quaternion_send(t_ms, w, x, y, z, *link.last_gyro)
    elif msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        m.local_position_ned_send(round(core.est_t_s * 1e3), *ap.pos, *ap.vel)
    elif msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
        hx, hy, hz = ap.home
        m.home_position_send(
            HOME_LAT_E7,
            HOME_LON_E7,
            round(-hz * 1000),
            hx,
            hy,
            hz,
            (1.0, 0.0, 0.0, 0.0),
            0.0,
            0.0,
            0.0,
            round(core.t_s * 1e6),
        )
    elif msg_id == mav.MAVLINK_MSG_ID_BATTERY_STATUS:
        cells = [4200] * 6 + [65535] * 4
        m.battery_status_send(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells, 1000, -1, -1, 90
        )
    elif msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        caps = (
            mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        )
        m.autopilot_version_send(caps, (1 << 24) | (15 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)
    else:
        return False
    return True
