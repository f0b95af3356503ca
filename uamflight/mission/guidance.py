"""Offboard guidance: the one owner of the position setpoint, streamed while the mission is alive.

The mission moves a *goal*; the streamer slews the setpoint toward it at a bounded speed (gentle
manoeuvres keep the observer's false residual small) and sends it to the autopilot each tick. It
sends only while the mission's heartbeat is fresh: if the mission task stalls, streaming stops and
the autopilot's offboard-loss failsafe takes over (we never rely on a library re-sending for us).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass

from uamflight.config.mission import GeofenceConfig
from uamflight.errors import MissionAborted
from uamflight.model.frames import wrap_pi
from uamflight.ports import Clock, Flight, Vec3
from uamflight.reasons import Reason

HEARTBEAT_STALE_S = 0.5  # like PX4's TRAJECTORY_STREAM_TIMEOUT_US: older means the mission is stuck


@dataclass
class GuidanceLimits:
    speed_m_s: float = 0.5
    yaw_rate_rad_s: float = 0.5
    rate_hz: float = 20.0


class Guidance:
    def __init__(
        self, flight: Flight, clock: Clock, geofence: GeofenceConfig, limits: GuidanceLimits
    ) -> None:
        self._flight = flight
        self._clock = clock
        self._fence = geofence
        self._lim = limits
        self._goal: Vec3 | None = None
        self._goal_yaw = 0.0
        self._sp: Vec3 | None = None
        self._sp_yaw = 0.0
        self._speed = limits.speed_m_s
        self._beat_s = -math.inf
        self._awaiting = 0  # autopilot commands the mission is waiting for (it is alive meanwhile)
        self.streaming = False
        self.sent = 0

    # --- what the phases use -----------------------------------------------------------------------
    def beat(self) -> None:
        """The mission is alive; call at least every HEARTBEAT_STALE_S."""
        self._beat_s = self._clock.now()

    @contextlib.contextmanager
    def awaiting_autopilot(self) -> Iterator[None]:
        """The mission awaits a bounded autopilot command: the stream beats for it meanwhile."""
        self._awaiting += 1
        self.beat()
        try:
            yield
        finally:
            self._awaiting -= 1
            self.beat()

    @property
    def last_beat_s(self) -> float:
        """Mission-clock time of the latest heartbeat (-inf before the first); read by the watchdog."""
        return self._beat_s

    def clamp(self, pos_ned_m: Vec3) -> Vec3:
        """Clip to the geofence: no setpoint ever leaves the configured box."""
        lo, hi = self._fence.min_ned_m, self._fence.max_ned_m
        return (
            min(max(pos_ned_m[0], lo[0]), hi[0]),
            min(max(pos_ned_m[1], lo[1]), hi[1]),
            min(max(pos_ned_m[2], lo[2]), hi[2]),
        )

    def hold_here(self) -> None:
        """Goal and setpoint at the current position and yaw (no jump when offboard starts)."""
        st = self._flight.state()
        from uamflight.model.frames import matrix_to_euler, quat_to_matrix

        yaw = matrix_to_euler(quat_to_matrix(st.q_wxyz))[2]
        self._sp = self._goal = self.clamp(st.pos_ned_m)
        self._sp_yaw = self._goal_yaw = yaw
        self.beat()
        self._send()

    def set_goal(self, pos_ned_m: Vec3, yaw_rad: float | None = None, speed_m_s: float | None = None) -> None:
        if not all(math.isfinite(v) for v in pos_ned_m):
            raise MissionAborted(Reason.BAD_SETPOINT, f"non-finite setpoint {pos_ned_m}")
        self._goal = self.clamp(pos_ned_m)
        if yaw_rad is not None:
            self._goal_yaw = wrap_pi(yaw_rad)
        self._speed = self._lim.speed_m_s if speed_m_s is None else speed_m_s
        self.beat()

    @property
    def goal(self) -> Vec3:
        if self._goal is None:
            raise MissionAborted(Reason.NO_SETPOINT, "guidance has no goal yet")
        return self._goal

    @property
    def goal_yaw(self) -> float:
        return self._goal_yaw

    def setpoint_at_goal(self) -> bool:
        """The streamed setpoint has reached the goal (the vehicle may still be on its way)."""
        return self._goal is not None and self._sp is not None and math.dist(self._sp, self._goal) < 1e-6

    def at_goal(self, tol_m: float, yaw_tol_rad: float = 0.05) -> bool:
        """True when the setpoint has reached the goal and the vehicle is within tol of it."""
        if self._goal is None or not self.setpoint_at_goal():
            return False
        st = self._flight.state()
        d_vehicle = math.dist(st.pos_ned_m, self._goal)
        speed = math.hypot(*st.vel_ned_m_s)
        from uamflight.model.frames import matrix_to_euler, quat_to_matrix

        yaw = matrix_to_euler(quat_to_matrix(st.q_wxyz))[2]
        yaw_err = abs(wrap_pi(yaw - self._goal_yaw))
        return d_vehicle < tol_m and speed < 0.1 and yaw_err < yaw_tol_rad

    # --- the streaming task ------------------------------------------------------------------------
    def _step(self, dt_s: float) -> None:
        if self._goal is None or self._sp is None:
            return
        gx, gy, gz = self._goal
        sx, sy, sz = self._sp
        dx, dy, dz = gx - sx, gy - sy, gz - sz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        step = self._speed * dt_s
        if d <= step:
            self._sp = self._goal
        else:
            k = step / d
            self._sp = (sx + k * dx, sy + k * dy, sz + k * dz)
        dyaw = wrap_pi(self._goal_yaw - self._sp_yaw)
        ystep = self._lim.yaw_rate_rad_s * dt_s
        self._sp_yaw = (
            self._goal_yaw if abs(dyaw) <= ystep else wrap_pi(self._sp_yaw + math.copysign(ystep, dyaw))
        )

    def _send(self) -> None:
        if self._sp is not None:
            self._flight.set_position_ned(self._sp, self._sp_yaw)
            self.sent += 1

    async def run(self) -> None:
        """Stream the setpoint at rate_hz while the heartbeat is fresh (runs until cancelled)."""
        dt = 1.0 / self._lim.rate_hz
        next_t = self._clock.now()
        while True:
            if self._awaiting:
                self.beat()
            fresh = self._clock.now() - self._beat_s <= HEARTBEAT_STALE_S
            self.streaming = fresh and self._sp is not None
            if self.streaming:
                self._step(dt)
                self._send()
            next_t += dt
            await self._clock.sleep_until(next_t)
