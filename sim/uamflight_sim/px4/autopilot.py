"""A PX4-like multicopter autopilot: modes, offboard-loss failsafe, land detector, loop scheduling.

Loops (as PX4 schedules them): position 50 Hz, attitude 250 Hz, rate 500 Hz (PX4: 400 Hz; 500 divides
the 1 kHz physics), allocation with every rate update. The control law is uamflight_sim.px4.control.

Modes (`Mode`, the simulated PX4's own; the in-process adapter maps them to ports.FlightMode):
disarmed; takeoff (climb at `takeoff_speed` to the altitude above home, then hold); hold (position
and yaw held where the mode began); offboard (position+yaw or velocity+yaw, refused unless a setpoint
is younger than 0.5 s); failsafe (offboard setpoint older than 0.5 s: hold
for `failsafe_hold_s`, then land); land (descend at `land_speed` until the land detector says landed,
then disarm after `disarm_after_land_s`, PX4's COM_DISARM_LAND).

Land detector (PX4 MulticopterLandDetector, simplified): no ground truth, only the estimate and the
thrust setpoint. Ground contact = commanding down but not moving down; maybe landed = ground contact
with low thrust and no rotation; landed = maybe landed for `landed_time_s`. While landed and armed the
motors idle unless the setpoint asks to climb. In land mode, ground contact ramps the thrust down like
PX4's landing so the detector can confirm. Auto-disarm after landing in any mode once airborne.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from uamflight.config.vehicle import VehicleConfig
from uamflight_sim.px4.control import (
    Allocator,
    AttitudeControl,
    G,
    PositionControl,
    Px4Params,
    RateControl,
    thrust_to_attitude,
)
from uamflight_sim.px4.modes import Mode

Vec3 = tuple[float, float, float]
NAN = float("nan")


@dataclass(frozen=True)
class AutopilotParams:
    px4: Px4Params = field(default_factory=Px4Params)
    takeoff_speed_m_s: float = 1.0  # MPC_TKO_SPEED (PX4 1.5)
    land_speed_m_s: float = 0.5  # MPC_LAND_SPEED (PX4 0.7)
    offboard_timeout_s: float = 0.5  # COM_OF_LOSS_T
    failsafe_hold_s: float = 2.0  # hold before the failsafe landing
    disarm_after_land_s: float = 1.0  # COM_DISARM_LAND (PX4 2)
    landed_time_s: float = 0.5
    pos_hz: float = 50.0
    att_hz: float = 250.0
    rate_hz: float = 500.0


class Autopilot:
    def __init__(
        self, vehicle: VehicleConfig, physics_hz: int, params: AutopilotParams | None = None
    ) -> None:
        self.params = params or AutopilotParams()
        px4 = self.params.px4
        self.div_pos = max(1, round(physics_hz / self.params.pos_hz))
        self.div_att = max(1, round(physics_hz / self.params.att_hz))
        self.div_rate = max(1, round(physics_hz / self.params.rate_hz))
        self.dt_pos = self.div_pos / physics_hz
        self.alloc = Allocator(vehicle)
        self.pos_ctl = PositionControl(px4)
        self.att_ctl = AttitudeControl(px4)
        self.rate_ctl = RateControl(px4, self.div_rate / physics_hz)
        self.n_motors = self.alloc.n
        self.mode: Mode = "disarmed"
        self.armed = False
        self.landed = True
        self.airborne_since_arm = False
        self.u = [0.0] * self.n_motors
        self.torque_sp = (0.0, 0.0, 0.0)  # normalized, PX4 vehicle_torque_setpoint
        self.thrust_sp = 0.0  # normalized collective
        self.q_sp = (1.0, 0.0, 0.0, 0.0)
        self.rate_sp = (0.0, 0.0, 0.0)
        # Estimate (set by the caller at the loop rates).
        self.pos: Vec3 = (0.0, 0.0, 0.0)
        self.vel: Vec3 = (0.0, 0.0, 0.0)
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.acc = [0.0, 0.0, 0.0]
        self._vel_prev: Vec3 | None = None
        # Setpoints.
        self.sp_kind = "position"
        self.sp_vec: Vec3 = (0.0, 0.0, 0.0)
        self.sp_yaw = 0.0
        self.sp_t = -math.inf
        self.hold_pos: Vec3 = (0.0, 0.0, 0.0)
        self.hold_yaw = 0.0
        self.home: Vec3 = (0.0, 0.0, 0.0)
        self.takeoff_z = 0.0
        self.ramp_z = 0.0
        self.mode_t = 0.0
        self.land_cap = 1.0
        self._contact_s = 0.0
        self._maybe_s = 0.0
        self._landed_s = 0.0

    # --- commands (the backend validates and calls these) ---------------------------------------
    def yaw(self) -> float:
        w, x, y, z = self.q
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def arm(self, t: float) -> None:
        self.armed = True
        self.airborne_since_arm = False
        self.home = self.pos
        self._enter("hold", t)

    def disarm(self) -> None:
        self.armed = False
        self.mode = "disarmed"
        self.u = [0.0] * self.n_motors
        self.pos_ctl.reset()
        self.rate_ctl.reset()

    def takeoff(self, t: float, altitude_m: float) -> None:
        self._enter("takeoff", t)
        self.takeoff_z = self.home[2] - altitude_m
        self.ramp_z = self.pos[2]
        self.landed = False

    def hold(self, t: float) -> None:
        self._enter("hold", t)

    def land(self, t: float) -> None:
        self._enter("land", t)

    def start_offboard(self, t: float) -> None:
        self._enter("offboard", t)

    def update_params(self, **changes: Any) -> None:
        """A parameter set (PX4's PARAM_SET): the named AutopilotParams fields take the new values."""
        self.params = replace(self.params, **changes)

    def set_setpoint(self, t: float, kind: str, vec: Vec3, yaw: float) -> None:
        self.sp_kind, self.sp_vec, self.sp_yaw, self.sp_t = kind, vec, yaw, t

    def _enter(self, mode: Mode, t: float) -> None:
        self.mode = mode
        self.mode_t = t
        self.hold_pos = self.pos
        self.hold_yaw = self.yaw()
        self.land_cap = 1.0

    # --- loops ------------------------------------------------------------------------------------
    def position_step(self, t: float) -> None:
        """50 Hz: modes, failsafe, land detector, position/velocity control -> attitude setpoint."""
        if self._vel_prev is not None:
            a = 0.5  # ~5 Hz low-pass of the differentiated velocity (PX4 uses the EKF's estimate)
            for i in range(3):
                self.acc[i] += a * ((self.vel[i] - self._vel_prev[i]) / self.dt_pos - self.acc[i])
        self._vel_prev = self.vel
        if not self.armed:
            return
        if self.mode == "offboard" and t - self.sp_t > self.params.offboard_timeout_s:
            self._enter("failsafe", t)
        if self.mode == "failsafe" and t - self.mode_t >= self.params.failsafe_hold_s:
            self._enter("land", t)
        pos_sp, vel_ff, yaw_sp = self._setpoint(t)
        px4 = self.params.px4
        if self.landed:
            wants_up = (
                pos_sp is not None and not math.isnan(pos_sp[2]) and pos_sp[2] < self.pos[2] - 0.1
            ) or (vel_ff[2] < -0.1)
            if not wants_up:
                self.u = [0.0] * self.n_motors
                self.pos_ctl.reset()
                self.rate_ctl.reset()
                self.thrust_sp = 0.0
                self._auto_disarm(t)
                return
            self.landed = False
            self._landed_s = self._maybe_s = self._contact_s = 0.0
        near_ground = self.pos[2] > self.home[2] - 0.05
        acc = (self.acc[0], self.acc[1], self.acc[2])
        thr = self.pos_ctl.update(self.dt_pos, self.pos, self.vel, acc, pos_sp, vel_ff, near_ground)
        q_sp, coll = thrust_to_attitude(thr, yaw_sp)
        if self.mode == "land" and self._contact_s > 0.2:
            self.land_cap = max(px4.thr_min, self.land_cap - 0.5 * self.dt_pos)
            coll = min(coll, self.land_cap)
        elif self.mode == "land":
            self.land_cap = max(coll, px4.thr_min)
        self.q_sp = q_sp
        self.thrust_sp = coll
        self._detect_landing(t, vel_ff)

    def _setpoint(self, t: float) -> tuple[Vec3 | None, Vec3, float]:
        m = self.mode
        if m == "offboard":
            if self.sp_kind == "position":
                return self.sp_vec, (0.0, 0.0, 0.0), self.sp_yaw
            return None, self.sp_vec, self.sp_yaw
        if m == "takeoff":
            # Position setpoint at the take-off altitude, climb rate limited (PX4: MPC_TKO_SPEED).
            self.pos_ctl.vz_up_max = self.params.takeoff_speed_m_s
            target = (self.home[0], self.home[1], self.takeoff_z)
            if abs(self.pos[2] - self.takeoff_z) < 0.03:
                self._enter("hold", t)
                self.hold_pos = target
                self.pos_ctl.vz_up_max = self.params.px4.z_vel_max_up
            return target, (0.0, 0.0, 0.0), self.hold_yaw
        if m == "land":
            return (
                (self.hold_pos[0], self.hold_pos[1], NAN),
                (0.0, 0.0, self.params.land_speed_m_s),
                self.hold_yaw,
            )
        return self.hold_pos, (0.0, 0.0, 0.0), self.hold_yaw  # hold, failsafe

    def _detect_landing(self, t: float, vel_ff: Vec3) -> None:
        px4 = self.params.px4
        dt = self.dt_pos
        vx, vy, vz = self.vel
        commanding_down = (
            self.mode == "land" or vel_ff[2] > 0.05 or self.pos_ctl.thr_sp[2] > -px4.thr_hover * 0.9
        )
        contact = commanding_down and abs(vz) < 0.1
        self._contact_s = self._contact_s + dt if contact else 0.0
        low_thrust = self.thrust_sp < px4.thr_min + 0.3 * (px4.thr_hover - px4.thr_min)
        still = math.hypot(vx, vy) < 0.25 and abs(vz) < 0.1
        maybe = self._contact_s > 0.2 and low_thrust and still
        self._maybe_s = self._maybe_s + dt if maybe else 0.0
        if self._maybe_s >= self.params.landed_time_s:
            self.landed = True
            self._landed_s = 0.0
        if self.pos[2] < self.home[2] - 0.3:
            self.airborne_since_arm = True

    def _auto_disarm(self, t: float) -> None:
        self._landed_s += self.dt_pos
        if self.airborne_since_arm and self._landed_s >= self.params.disarm_after_land_s:
            self.disarm()

    def attitude_step(self) -> None:
        if self.armed and not self.landed:
            self.rate_sp = self.att_ctl.update(self.q, self.q_sp)

    def rate_step(self, gyro: Vec3) -> list[float]:
        if not self.armed or self.landed:
            return self.u
        self.torque_sp = self.rate_ctl.update(gyro, self.rate_sp, integrate=True, yaw_sat=self.alloc.yaw_sat)
        tx, ty, tz = self.torque_sp
        self.u = self.alloc.allocate(self.thrust_sp, tx, ty, tz)
        return self.u

    def hover_thrust_n(self) -> float:
        return float(self.params.px4.thr_hover * self.alloc.thrust_scale_n / G)
