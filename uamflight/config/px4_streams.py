"""PX4's onboard-link streams that uamflight never reads, by MAVLink name and message id.

PX4 starts a link in onboard mode (MAV_x_MODE 2, the companion computer's) with a long list of streams
(src/modules/mavlink/mavlink_main.cpp, `case MAVLINK_MODE_ONBOARD`): ATTITUDE at 100 Hz,
GLOBAL_POSITION_INT at 50 Hz, ODOMETRY at 30 Hz, and a dozen more at 10 Hz. MAVSDK's core receives and
parses every one of them, read or not; `flight.stop_streams` stops them on our link at start
(SET_MESSAGE_INTERVAL -1, which PX4 applies to the link it arrived on). None of them feeds MAVSDK's
telemetry that we read: position and velocity are LOCAL_POSITION_NED, attitude ATTITUDE_QUATERNION,
landed EXTENDED_SYS_STATE, health SYS_STATUS and HOME_POSITION, battery BATTERY_STATUS; TIMESYNC and
HEARTBEAT are never stopped.
"""

from __future__ import annotations

UNUSED_ONBOARD_STREAMS: dict[str, int] = {
    "ATTITUDE": 30,
    "GLOBAL_POSITION_INT": 33,
    "ODOMETRY": 331,
    "ALTITUDE": 141,
    "ATTITUDE_TARGET": 83,
    "POSITION_TARGET_LOCAL_NED": 85,
    "POSITION_TARGET_GLOBAL_INT": 87,
    "VFR_HUD": 74,
    "ESC_INFO": 290,
    "ESC_STATUS": 291,
    "DISTANCE_SENSOR": 132,
    "OBSTACLE_DISTANCE": 330,
    "MOUNT_ORIENTATION": 265,
    "RC_CHANNELS": 65,
    "DEBUG": 254,
    "DEBUG_VECT": 250,
    "DEBUG_FLOAT_ARRAY": 350,
    "NAMED_VALUE_FLOAT": 251,
}
