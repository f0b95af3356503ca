"""PX4 over MAVSDK 4.x: the `Flight` port on the drone and in wire-level SITL (see flight.py)."""

from uamflight.backends.mavsdk.conversions import AutopilotTime, MotorMapping, px4_mode
from uamflight.backends.mavsdk.flight import MavsdkFlight
from uamflight.backends.mavsdk.telemetry import Rates, Stats

__all__ = ["AutopilotTime", "MavsdkFlight", "MotorMapping", "Rates", "Stats", "px4_mode"]
