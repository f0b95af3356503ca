"""Pieces of the MAVSDK backend that are plain data: sample fan-out, the autopilot-time map, PX4 modes,
the PWM -> normalized motor mapping. No MAVSDK import here, so all of it is unit-testable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from uamflight.backends.px4_modes import (
    PX4_MAIN_AUTO,
    PX4_MAIN_OFFBOARD,
    PX4_SUB_LAND,
    PX4_SUB_LOITER,
    PX4_SUB_TAKEOFF,
    px4_main_sub,
)
from uamflight.ports import FlightMode

#: Per-subscriber queue bound: 40 s of 250 Hz samples before one is dropped (counted).

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED = 1, 128
MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY = 5, 6


def px4_mode(custom_mode: int, armed: bool, system_status: int) -> FlightMode:
    """The port's mode from a PX4 HEARTBEAT.

    PX4 has no "failsafe" mode: in a failsafe it flies the action's mode (Hold, Land) and reports
    system_status CRITICAL (or EMERGENCY); outside offboard we call that "failsafe".
    """
    if not armed:
        return "disarmed"
    main, sub = px4_main_sub(custom_mode)
    mode: FlightMode = "unknown"
    if main == PX4_MAIN_OFFBOARD:
        return "offboard"
    if main == PX4_MAIN_AUTO:
        mode = {PX4_SUB_TAKEOFF: "takeoff", PX4_SUB_LOITER: "hold", PX4_SUB_LAND: "land"}.get(sub, "unknown")  # type: ignore[assignment]
    if system_status in (MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY):
        return "failsafe"
    return mode


@dataclass(frozen=True)
class MotorMapping:
    """PX4 ACTUATOR_OUTPUT_STATUS values -> actuator_motors 0..1 in the vehicle's rotor order.

    PX4 fills the message from actuator_outputs instance 0, in its output order; with the output
    functions MAIN1..n = Motor 1..n (the vehicle config's rotor order is PX4's) output i is rotor i.
    For PWM ESCs the values are microseconds: u = (pwm - pwm_min) / (pwm_max - pwm_min), clipped to
    0..1, which inverts PX4's linear output scaling when THR_MDL_FAC = 0 (PWM_MAIN_MINn / MAXn must
    match `pwm_min_us` / `pwm_max_us`; PWM_MAIN_DISn, below the minimum, reads as 0). DShot
    (0..1999 over 48..2047) or a simulator output (0..1) need their own min/max here.
    """

    pwm_min_us: float = 1000.0
    pwm_max_us: float = 2000.0

    def normalize(self, outputs: Sequence[float], n_rotors: int) -> tuple[float, ...]:
        span = self.pwm_max_us - self.pwm_min_us
        out = []
        for v in outputs[:n_rotors]:
            u = (float(v) - self.pwm_min_us) / span
            out.append(math.nan if not math.isfinite(u) else min(1.0, max(0.0, u)))
        if len(out) < n_rotors:
            raise ValueError(f"{len(out)} actuator outputs, the vehicle has {n_rotors} rotors")
        return tuple(out)


class AutopilotTime:
    """Maps the autopilot's sample times (time_usec, its boot clock) onto the app's Clock.

    offset = the smallest (arrival time - sample time) seen: the sample that travelled fastest bounds
    the clock difference best, and a sample can never arrive before it was taken, so a mapped time is
    never in the future. The offset creeps up by `drift_s_per_s` between samples (and is pulled back
    by the next fast one), so crystal drift between the two clocks cannot make it stale. Gyro and
    motor samples share one map: the observer sees both on the same time base.

    A sample time more than `REBOOT_BACKSTEP_S` behind the last one is a new boot of the autopilot (its
    clock starts from zero again): the map starts over from that sample and `boots` counts it. Without
    this, the old offset would put every later sample far in the past (samples of the two streams cross by
    milliseconds, never by a second).
    """

    REBOOT_BACKSTEP_S = 1.0

    def __init__(self, drift_s_per_s: float = 1e-4) -> None:
        self.offset_s: float | None = None
        self._drift = drift_s_per_s
        self._last_now: float | None = None
        self._last_t = -math.inf
        self.boots = 0  # new boots seen since the first sample

    def to_app(self, t_autopilot_s: float, now_s: float) -> float:
        d = now_s - t_autopilot_s
        if t_autopilot_s < self._last_t - self.REBOOT_BACKSTEP_S:
            self.boots += 1
            self.offset_s = None
        self._last_t = t_autopilot_s
        if self.offset_s is None or self._last_now is None:
            self.offset_s = d
        else:
            self.offset_s = min(self.offset_s + self._drift * max(0.0, now_s - self._last_now), d)
        self._last_now = now_s
        return t_autopilot_s + self.offset_s

    def to_autopilot(self, t_app_s: float) -> float:
        """The inverse, for reports (ground truth is on the autopilot's clock in SITL)."""
        return t_app_s - (self.offset_s or 0.0)
