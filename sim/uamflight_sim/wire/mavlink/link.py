"""The MAVLink face of the simulated autopilot: what PX4 says and answers on its onboard link.

`Px4Link` wraps the emulated autopilot of a `SimulatedSystem` (uamflight_sim.px4.autopilot, the one autopilot
of the
simulator) and speaks MAVLink 2 with pymavlink, as sysid 1 / compid 1 with PX4 heartbeats, so MAVSDK
applies its PX4 quirks. What MAVSDK needs from an autopilot is in shared notes/mavsdk.md section 6:

- HEARTBEAT with PX4's custom_mode encoding (main << 16 | sub << 24) and SAFETY_ARMED; in a failsafe
  PX4 reports the failsafe action's mode with system_status CRITICAL, and so do we.
- SYS_STATUS with the gyro/accel/mag, VISION_POSITION (indoor mocap: local position) and PREARM bits.
- Commands (COMMAND_LONG, ACK from 1/1 to the sender): ARM_DISARM, NAV_TAKEOFF, NAV_LAND, DO_SET_MODE,
  SET_MESSAGE_INTERVAL, REQUEST_MESSAGE; anything else UNSUPPORTED. Every COMMAND_LONG is recorded.
- PARAM_REQUEST_READ / _LIST / PARAM_SET with a PARAM_VALUE answer (MIS_TAKEOFF_ALT etc.), REAL32 or,
  for PX4's INT32 parameters, INT32 encoded bytewise as PX4 does.
- SET_POSITION_TARGET_LOCAL_NED into the autopilot's offboard setpoint. OFFBOARD is refused unless a
  setpoint arrived within COM_OF_LOSS_T; the autopilot's own offboard-loss failsafe does the rest.
- Streams at PX4-like default intervals, changed by SET_MESSAGE_INTERVAL like PX4 does per link.
  HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS carry the simulated gyro and motor samples themselves (time_usec
  = the sample's sim time, the autopilot's boot time), decimated to the requested interval.

Motor outputs are PWM like a real PX4 with PWM_MAIN_MINn 1000 / MAXn 2000 / DISn 900 [us] and a linear
thrust curve (THR_MDL_FAC 0): pwm = 1000 + 1000 u for u = actuator_motors 0..1.
"""

from __future__ import annotations

import math
import socket
import struct
import sys
from typing import Any

from pymavlink.dialects.v20 import common as mav

from uamflight.backends.px4_modes import (
    PX4_MAIN_AUTO,
    PX4_MAIN_OFFBOARD,
    PX4_SUB_LAND,
    PX4_SUB_LOITER,
    PX4_SUB_TAKEOFF,
)
from uamflight_sim.system import SimulatedSystem
from uamflight_sim.wire.mavlink.boot import Boots
from uamflight_sim.wire.mavlink.streams import (
    ENCODERS,
    AutopilotSnapshot,
    actuator_output_status,
    highres_imu,
    pwm_outputs_us,
    servo_output_raw,
)
from uamflight_sim.wire.mavlink.wire import LinkRecord, UdpOut

SYSID, COMPID = 1, 1
# MAV_RESULT (typed here: the generated dialect's constants are untyped)
R_ACCEPTED, R_TEMPORARILY_REJECTED, R_DENIED, R_UNSUPPORTED = 0, 1, 2, 3
#: The parameters PX4 types INT32 (the rest are FLOAT): answered bytewise as PX4 does.
INT32_PARAMS = frozenset({"COM_OBL_RC_ACT", "EKF2_EV_CTRL", "IMU_INTEG_RATE", "COM_RCL_EXCEPT"})
FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: force (MAVSDK's kill() and its buggy arm_force())
# PX4-like default intervals on an onboard link [s]; 0 = not streamed until requested.
DEFAULT_INTERVAL_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.2,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.01,  # 100 Hz: PX4's onboard mode (mavlink_main.cpp), unread by the app
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.02,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0 / 30.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_HIGHRES_IMU: 0.02,
    mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 0.0,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 0.0,
}
_SAMPLE_STREAMS = (
    mav.MAVLINK_MSG_ID_HIGHRES_IMU,
    mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
)


def _rx_parser() -> Any:
    p = mav.MAVLink(None)
    p.robust_parsing = True  # bad bytes come back as BAD_DATA messages instead of an exception
    return p


class Px4Link:
    def __init__(self, core: SimulatedSystem, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.core = core
        self.ap = core.ap
        self.out = UdpOut(sock, addr)
        self.mav = mav.MAVLink(self.out, srcSystem=SYSID, srcComponent=COMPID)
        self._rx = _rx_parser()
        self.rec = LinkRecord()
        self.params: dict[str, float] = {
            "MIS_TAKEOFF_ALT": 2.5,
            "COM_OF_LOSS_T": self.ap.params.offboard_timeout_s,
            "COM_OBL_RC_ACT": 5.0,  # hold, then land (our failsafe)
            "MPC_LAND_SPEED": self.ap.params.land_speed_m_s,
            "MPC_TKO_SPEED": self.ap.params.takeoff_speed_m_s,
            "COM_DISARM_LAND": self.ap.params.disarm_after_land_s,
            # What deploy/PX4.md asks for and `uamflight preflight` reads: EV position and yaw fused,
            # the IMU integrated at the HIGHRES_IMU rate, RC loss not ending offboard.
            "EKF2_EV_CTRL": 15.0,
            "IMU_INTEG_RATE": 250.0,
            "COM_RCL_EXCEPT": 4.0,
        }
        self.interval_s = dict(DEFAULT_INTERVAL_S)
        self._next_s = dict.fromkeys(self.interval_s, 0.0)
        self._next_sample_s = dict.fromkeys(_SAMPLE_STREAMS, -math.inf)
        self.failsafe_latched = False
        self.last_gyro: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.battery_v = 25.2
        self.boots = Boots()

    # --- reboot (boot.py) -----------------------------------------------------------------------------
    def begin_reboot(self, down_s: float) -> None:
        """The flight controller restarts now and is back `down_s` later (a new boot)."""
        if not 0.0 < down_s <= 60.0:
            raise ValueError(f"reboot time {down_s} s is not in (0, 60]")
        t, ap = self.core.t_s, self.ap
        self.boots.down_until_s = t + down_s
        self.boots.reboots.append((t, t + down_s))
        self.out.up = False  # nothing sent or read while it boots
        ap.disarm()  # no outputs: the ESCs stop the motors
        ap.sp_t = -math.inf  # the offboard setpoint went with the old boot
        ap.pos_ctl.reset()
        ap.rate_ctl.reset()

    def _boot(self, t: float) -> None:
        self.boots.boot_s, self.boots.down_until_s = t, math.nan
        self.mav = mav.MAVLink(self.out, srcSystem=SYSID, srcComponent=COMPID)  # sequence numbers from 0
        self.interval_s = dict(DEFAULT_INTERVAL_S)  # message intervals are per boot
        self._next_s = dict.fromkeys(self.interval_s, t)
        self._next_sample_s = dict.fromkeys(_SAMPLE_STREAMS, -math.inf)
        self.failsafe_latched = False
        self.ap.landed = True  # PX4's land detector starts landed
        self.out.up = True

    # --- receive --------------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        if not self.out.up or self.out.drop():
            return
        for m in self._parse(data):
            self.rec.received += 1
            handler = getattr(self, "_on_" + m.get_type().lower(), None)
            if handler is None:
                continue
            try:
                handler(m)
            except (ValueError, TypeError, OverflowError, IndexError) as exc:  # a bad field: PX4 ignores it
                print(f"px4_mavlink: {m.get_type()} ignored: {exc}", file=sys.stderr)

    def _parse(self, data: bytes) -> list[Any]:
        """The frames of one datagram; garbage is dropped and counted in `rec.bad_data`.

        Not `parse_buffer`: it raises on the first bad byte and loses the frames it had already parsed,
        and a truncated frame left in its buffer would swallow the next datagram. UDP never splits a
        frame, so every datagram starts from a clean parser.
        """
        rx = self._rx
        if rx.buf_len():
            self.rec.bad_data += 1
            rx = self._rx = _rx_parser()
        out: list[Any] = []
        chunk = data
        for _ in range(len(data) + 1):  # each message consumes at least one byte
            try:
                m = rx.parse_char(chunk)
            except mav.MAVError:  # robust parsing still raises on unknown incompat flags
                self.rec.bad_data += 1
                self._rx = _rx_parser()
                break
            chunk = b""
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                self.rec.bad_data += 1
                continue
            out.append(m)
        return out

    def _ack(self, m: Any, command: int, result: int) -> None:
        self.mav.command_ack_send(command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _on_command_long(self, m: Any) -> None:
        t = self.core.t_s
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self.rec.commands.append((t, m.command, params))
        if m.target_system not in (0, SYSID) or m.target_component not in (0, COMPID):
            return
        self._ack(m, m.command, self._command(m.command, params, t))

    def _command(self, cmd: int, p: tuple[float, ...], t: float) -> int:
        ap = self.ap
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1.0:
                if not ap.landed:
                    return R_DENIED
                if not ap.armed:
                    ap.arm(t)
                    self.failsafe_latched = False
                return R_ACCEPTED
            if ap.armed and not ap.landed and p[1] != FORCE_MAGIC:
                return R_DENIED  # PX4 refuses to disarm in the air unless forced
            ap.disarm()
            return R_ACCEPTED
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(t, p[6])
        if cmd == mav.MAV_CMD_NAV_LAND:
            if not ap.armed:
                return R_DENIED
            ap.land(t)
            self.failsafe_latched = False
            return R_ACCEPTED
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            return self._set_mode(t, round(p[1]), round(p[2]))
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(round(p[0]), p[1])
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            return R_ACCEPTED if self._send_once(round(p[0])) else R_UNSUPPORTED
        if cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_once(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            return R_ACCEPTED
        return R_UNSUPPORTED

    def _takeoff(self, t: float, alt_amsl: float) -> int:
        ap = self.ap
        if ap.armed and ap.mode == "takeoff":
            # Already taking off: ACCEPTED, as PX4's Commander.cpp answers NAV_TAKEOFF in AUTO_TAKEOFF. On a
            # lossy link this is the common case (the first ACK lost, the command sent again); found by the
            # 30 % loss case of the companion fault campaign.
            return R_ACCEPTED
        if not ap.armed or not ap.landed:
            return R_DENIED
        # MAVSDK sends NaN: PX4 then climbs to MIS_TAKEOFF_ALT above home (local frame: alt = -z).
        alt = self.params["MIS_TAKEOFF_ALT"] if math.isnan(alt_amsl) else alt_amsl + ap.home[2]
        if not (0.0 < alt <= 100.0):
            return R_DENIED
        ap.takeoff(t, alt)
        self.failsafe_latched = False
        return R_ACCEPTED

    def _set_mode(self, t: float, main: int, sub: int) -> int:
        ap = self.ap
        if main == PX4_MAIN_OFFBOARD:
            # PX4: no offboard without a live setpoint stream (and we need to be flying it).
            age = t - ap.sp_t
            if not ap.armed or age > self.params["COM_OF_LOSS_T"]:
                self.rec.offboard_requests.append((t, R_TEMPORARILY_REJECTED, age))
                return R_TEMPORARILY_REJECTED
            self.rec.offboard_requests.append((t, R_ACCEPTED, age))
            ap.start_offboard(t)
        elif main == PX4_MAIN_AUTO and sub == PX4_SUB_LOITER:
            if not ap.armed:
                return R_ACCEPTED  # disarmed PX4 accepts Hold; nothing to fly
            ap.hold(t)
        elif main == PX4_MAIN_AUTO and sub == PX4_SUB_LAND:
            if not ap.armed:
                return R_DENIED
            ap.land(t)
        elif main == PX4_MAIN_AUTO and sub == PX4_SUB_TAKEOFF:
            return self._takeoff(t, math.nan)
        else:
            return R_DENIED  # manual modes need RC; the simulator has none
        self.failsafe_latched = False
        return R_ACCEPTED

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        if msg_id not in self.interval_s:
            return R_UNSUPPORTED
        self.rec.intervals_us[msg_id] = interval_us
        if interval_us < 0:
            self.interval_s[msg_id] = 0.0
        elif interval_us == 0:
            self.interval_s[msg_id] = DEFAULT_INTERVAL_S[msg_id]
        else:
            self.interval_s[msg_id] = interval_us * 1e-6
        self._next_s[msg_id] = self.core.t_s
        if msg_id in self._next_sample_s:
            self._next_sample_s[msg_id] = -math.inf
        return R_ACCEPTED

    def _on_set_position_target_local_ned(self, m: Any) -> None:
        if m.target_system not in (0, SYSID):
            return
        mask = m.type_mask
        t = self.core.t_s
        if not mask & 0b111:
            kind, vec = "position", (m.x, m.y, m.z)
        elif not mask & 0b111000:
            kind, vec = "velocity", (m.vx, m.vy, m.vz)
        else:
            return  # acceleration / force setpoints: not flown by this autopilot
        if not all(math.isfinite(v) for v in vec):
            return
        yaw = m.yaw if not mask & 0x400 and math.isfinite(m.yaw) else self.ap.sp_yaw
        self.ap.set_setpoint(t, kind, (float(vec[0]), float(vec[1]), float(vec[2])), float(yaw))
        rec = self.rec
        gap = t - rec.last_setpoint_s
        if self.ap.armed and math.isfinite(gap) and gap > rec.setpoint_gap_max_s:
            rec.setpoint_gap_max_s, rec.setpoint_gap_max_end_s = gap, t
        rec.setpoints += 1
        rec.last_setpoint_s = t

    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        value = self.params[name]
        if name in INT32_PARAMS:  # PX4 encodes bytewise: the int32's bytes in the float field
            wire, kind = struct.unpack("<f", struct.pack("<i", round(value)))[0], mav.MAV_PARAM_TYPE_INT32
        else:
            wire, kind = value, mav.MAV_PARAM_TYPE_REAL32
        self.mav.param_value_send(name.encode(), wire, kind, len(names), names.index(name))

    def set_param(self, name: str, value: float) -> None:
        """Set a parameter as a PARAM_SET would (the world's `--param`, a misconfigured autopilot)."""
        if name not in self.params:
            raise KeyError(f"unknown parameter {name!r}; known: {', '.join(sorted(self.params))}")
        self.params[name] = float(value)
        if name == "COM_OF_LOSS_T":
            self.ap.update_params(offboard_timeout_s=float(value))

    def _on_param_request_read(self, m: Any) -> None:
        names = sorted(self.params)
        name = (
            m.param_id if m.param_index < 0 else (names[m.param_index] if m.param_index < len(names) else "")
        )
        if name in self.params:
            self._param_value(name)

    def _on_param_request_list(self, m: Any) -> None:
        for name in sorted(self.params):
            self._param_value(name)

    def _on_param_set(self, m: Any) -> None:
        value = float(m.param_value)
        if m.param_id in INT32_PARAMS:
            value = float(struct.unpack("<i", struct.pack("<f", m.param_value))[0])
        if m.param_id in self.params and math.isfinite(value):
            self.set_param(m.param_id, value)
        if m.param_id in self.params:
            self._param_value(m.param_id)

    # --- send -----------------------------------------------------------------------------------------
    def _count(self, msg_id: int) -> None:
        self.rec.sent_count[msg_id] = self.rec.sent_count.get(msg_id, 0) + 1

    def snapshot(self) -> AutopilotSnapshot:
        """What the autopilot publishes now (its estimate, mode and the link's failsafe/battery state)."""
        ap, core = self.ap, self.core
        acc = ap.acc
        return AutopilotSnapshot(
            t_s=self.boots.since(core.t_s),
            est_t_s=self.boots.since(core.est_t_s),
            mode=ap.mode,
            armed=ap.armed,
            landed=ap.landed,
            failsafe=self.failsafe_latched,
            q_wxyz=ap.q,
            pos_ned_m=ap.pos,
            vel_ned_m_s=ap.vel,
            acc_ned_m_s2=(acc[0], acc[1], acc[2]),
            home_ned_m=ap.home,
            gyro_rad_s=self.last_gyro,
            battery_v=self.battery_v,
        )

    def on_gyro(self, t: float, g: tuple[float, float, float]) -> None:
        """Each simulated gyro sample; a HIGHRES_IMU if the stream's interval has passed."""
        self.last_gyro = g
        if self._due_sample(mav.MAVLINK_MSG_ID_HIGHRES_IMU, t):
            self.mav.send(highres_imu(self.boots.since(t), self.snapshot(), self.mav))
            self._count(mav.MAVLINK_MSG_ID_HIGHRES_IMU)

    def on_motors(self, t: float, u: tuple[float, ...]) -> None:
        pwm = pwm_outputs_us(u, self.ap.armed)
        if self._due_sample(mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, t):
            self.mav.send(actuator_output_status(self.boots.since(t), pwm, self.mav))
            self._count(mav.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS)
        if self._due_sample(mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, t):
            self.mav.send(servo_output_raw(self.boots.since(t), pwm, self.mav))
            self._count(mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)

    def _due_sample(self, msg_id: int, t: float) -> bool:
        """Decimate a sample stream to its interval on average (100 Hz out of 250 Hz: 4-8-4-8 ms)."""
        iv = self.interval_s[msg_id]
        due = self._next_sample_s[msg_id]
        if iv <= 0.0 or t < due - 0.5e-3:  # half a physics step of slack
            return False
        self._next_sample_s[msg_id] = due + iv if t - due < iv else t + iv  # re-anchor after a gap
        return True

    def periodic(self) -> None:
        """Streams due at the current sim time (the sample-driven ones are sent by on_gyro/on_motors)."""
        t = self.core.t_s
        if self.boots.down:
            if t < self.boots.down_until_s:
                return
            self._boot(t)
        ap = self.ap
        if ap.mode == "failsafe":
            self.failsafe_latched = True
        for msg_id, iv in self.interval_s.items():
            if iv <= 0.0 or msg_id in _SAMPLE_STREAMS or t < self._next_s[msg_id]:
                continue
            self._next_s[msg_id] = max(self._next_s[msg_id] + iv, t)
            self._send_once(msg_id)

    def _send_once(self, msg_id: int) -> bool:
        encode = ENCODERS.get(msg_id)
        if encode is None:
            return False
        self.mav.send(encode(self.snapshot(), self.mav))
        self._count(msg_id)
        return True
