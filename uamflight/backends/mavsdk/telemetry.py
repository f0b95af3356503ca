"""The latest-value store of `MavsdkFlight`: one handler per telemetry stream, the link watchdog, and the
gyro/motor fan-out (a mixin: the stream handlers and the commands share one state, split for size).

Every handler runs on the loop, called by the inbox's drain (MAVSDK's callbacks, inbox.py) or by the
splitter (the samples, splitter.py), and only replaces fields of an immutable `VehicleState`, so a
reader never sees half an update.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

from mavsdk import logging as mavsdk_logging
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkMessage
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync

from uamflight.backends.mavsdk.conversions import (
    MAV_MODE_FLAG_SAFETY_ARMED,
    AutopilotTime,
    MotorMapping,
    px4_mode,
)
from uamflight.backends.mavsdk.inbox import Inbox
from uamflight.backends.mavsdk.splitter import SampleLink
from uamflight.errors import FlightError
from uamflight.ports import Clock, FlightMode, GyroSample, MotorSample, VehicleState
from uamflight.streams import FanOut

log = logging.getLogger("uamflight.backends.mavsdk")
READY_NEEDS = frozenset({"heartbeat", "position", "attitude", "landed", "health", "rates"})

#: The link watchdog's tick [s]; also the longest a non-gyro message waits in the inbox.
LINK_TICK_S = 0.05

#: A heartbeat older than a commanded mode change may still be on its way: believe the ACK this long.
MODE_ACK_GRACE_S = 0.3


@dataclass
class Rates:
    """Stream rates asked of the autopilot [Hz] (PX4 applies them to the link they arrive on)."""

    position_hz: float = 50.0
    attitude_hz: float = 50.0
    landed_hz: float = 10.0
    heartbeat_hz: float = 5.0  # faster mode feedback: a failsafe is seen within 0.2 s


@dataclass
class Stats:
    gyro_samples: int = 0
    motor_samples: int = 0
    attitude_samples: int = 0
    setpoints_sent: int = 0
    setpoints_stale: int = 0
    setpoint_errors: int = 0
    bad_messages: int = 0
    link_losses: int = 0
    command_retries: int = 0  # commands sent again after no answer (a lossy link)
    autopilot_reboots: int = 0  # new boots of the autopilot seen (its sample clock started again)
    rate_errors: list[str] = field(default_factory=list)
    streams_stopped: tuple[str, ...] = ()


_LOG_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}


def route_mavsdk_log() -> None:
    """MAVSDK's C++ core prints to stdout by default (it would corrupt `--json`): into `logging` instead."""
    mavsdk_log = logging.getLogger("mavsdk")

    def _cb(level: int, message: str, file: str | None, line: int) -> bool:
        mavsdk_log.log(_LOG_LEVELS.get(int(level), logging.INFO), "%s", message)
        return True  # True: no default print

    mavsdk_logging.log_subscribe(_cb)


def sync_plugin(plugin: Any) -> Any:
    """The MAVSDK sync-API plugin under a mavsdk.asyncio wrapper (the wrapper keeps it as `_plugin`)."""
    inner = getattr(plugin, "_plugin", None)
    if inner is None:
        raise FlightError(
            f"this MAVSDK's {type(plugin).__name__} has no sync plugin inside (MAVSDK 4.x needed)"
        )
    return inner


class TelemetryStore:
    _clock: Clock
    _n_rotors: int
    motor_map: MotorMapping
    link_timeout_s: float
    time_map: AutopilotTime
    stats: Stats
    _gyro: FanOut[GyroSample]
    _motors: FanOut[MotorSample]
    _ready: asyncio.Event
    _new_boot: asyncio.Event
    _seen: set[str]
    _state: VehicleState
    _local_ok: bool
    _home_ok: bool
    _link_ok: bool
    _last_rx_s: float
    _mode_ack_s: float
    _last_gyro_t: float
    _last_motor_t: float
    _splitter: SampleLink | None

    def _subscribe_all(
        self, inbox: Inbox, tel: TelemetryAsync, direct: MavlinkDirectAsync, samples: bool
    ) -> list[tuple[Callable[[Any], None], Any]]:
        """Every stream through MAVSDK's sync API into one inbox (inbox.py says why not through
        mavsdk.asyncio's generators); the (unsubscribe, handle) pairs. Only the gyro wakes the loop."""
        t, d = sync_plugin(tel), sync_plugin(direct)
        streams: list[tuple[str, Callable[[Any], Any], Callable[[Any], None], Callable[[Any], None]]] = [
            (
                "heartbeat",
                partial(d.subscribe_message, "HEARTBEAT"),
                d.unsubscribe_message,
                self._on_heartbeat,
            ),
            (
                "position",
                t.subscribe_position_velocity_ned,
                t.unsubscribe_position_velocity_ned,
                self._on_position,
            ),
            (
                "attitude",
                t.subscribe_attitude_quaternion,
                t.unsubscribe_attitude_quaternion,
                self._on_attitude,
            ),
            ("landed", t.subscribe_landed_state, t.unsubscribe_landed_state, self._on_landed),
            ("health", t.subscribe_health, t.unsubscribe_health, self._on_health),
            ("battery", t.subscribe_battery, t.unsubscribe_battery, self._on_battery),
            ("imu", t.subscribe_imu, t.unsubscribe_imu, self._on_imu),
            (
                "motors",
                partial(d.subscribe_message, "ACTUATOR_OUTPUT_STATUS"),
                d.unsubscribe_message,
                self._on_motors,
            ),
        ]
        if not samples:  # the splitter decodes them, and the pose (sample_path: direct)
            streams = [s for s in streams if s[0] not in ("imu", "motors", "position", "attitude")]
        handles: list[tuple[Callable[[Any], None], Any]] = []
        try:
            for name, subscribe, unsubscribe, fn in streams:
                cb = inbox.callback(self._receiver(name, fn), urgent=name == "imu")
                handles.append((unsubscribe, subscribe(cb)))
        except Exception:
            for unsubscribe, handle in handles:
                unsubscribe(handle)
            raise
        return handles

    def _receiver(self, name: str, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        """The loop-side handler of stream `name` (called by the inbox's drain): `fn`, then the link's
        bookkeeping."""

        def receive(item: Any) -> None:
            try:
                fn(item)
            except (ValueError, KeyError, TypeError, IndexError) as exc:
                self.stats.bad_messages += 1  # MAVLink garbage: counted, never a crash of the loop
                log.debug("bad %s message: %s", name, exc)
                return
            self._last_rx_s = self._clock.now()
            if name not in self._seen:
                self._seen.add(name)
                self._maybe_ready()

        return receive

    def _maybe_ready(self) -> None:
        if self._seen >= READY_NEEDS:
            self._link_ok = True
            self._update(healthy=self._healthy())
            self._ready.set()

    # --- telemetry into the store ---------------------------------------------------------------------
    def _update(self, **kw: Any) -> None:
        self._state = replace(self._state, **kw)

    def _healthy(self) -> bool:
        return self._link_ok and self._local_ok and self._home_ok

    def _on_heartbeat(self, msg: MavlinkMessage) -> None:
        if msg.component_id != 1:
            return  # a camera, a gimbal: not the autopilot
        f = json.loads(msg.fields_json)
        armed = bool(int(f["base_mode"]) & MAV_MODE_FLAG_SAFETY_ARMED)
        mode = px4_mode(int(f["custom_mode"]), armed, int(f["system_status"]))
        if self._clock.now() - self._mode_ack_s < MODE_ACK_GRACE_S:
            return  # possibly sent before the mode change we just had acknowledged
        self._update(armed=armed, mode=mode)
        if not self._link_ok and self._ready.is_set():
            self._link_ok = True  # back, and we know the mode again: the first heartbeat says so
            log.warning("autopilot link back")
            self._update(healthy=self._healthy())

    def _on_position(self, pv: Any) -> None:
        p, v = pv.position, pv.velocity
        self._update(
            t_s=self._clock.now(),
            pos_ned_m=(p.north_m, p.east_m, p.down_m),
            vel_ned_m_s=(v.north_m_s, v.east_m_s, v.down_m_s),
        )

    def _on_attitude(self, q: Any) -> None:
        self.stats.attitude_samples += 1
        self._update(q_wxyz=(q.w, q.x, q.y, q.z))

    def _on_position_fields(self, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> None:
        """LOCAL_POSITION_NED from the splitter (sample_path: direct); `_on_position`'s fields."""
        now = self._clock.now()
        self._update(t_s=now, pos_ned_m=(x, y, z), vel_ned_m_s=(vx, vy, vz))
        self._direct_seen("position", now)

    def _on_attitude_fields(self, w: float, x: float, y: float, z: float) -> None:
        """ATTITUDE_QUATERNION from the splitter (sample_path: direct)."""
        self.stats.attitude_samples += 1
        self._update(q_wxyz=(w, x, y, z))
        self._direct_seen("attitude", self._clock.now())

    def _direct_seen(self, name: str, now: float) -> None:
        # what `_receiver` does for a stream through MAVSDK
        self._last_rx_s = now
        if name not in self._seen:
            self._seen.add(name)
            self._maybe_ready()

    def _on_landed(self, ls: Any) -> None:
        self._update(landed=ls == LandedState.ON_GROUND)

    def _on_health(self, h: Any) -> None:
        # Indoor mocap: local position and home, never health_all_ok (it needs GPS).
        self._local_ok, self._home_ok = bool(h.is_local_position_ok), bool(h.is_home_position_ok)
        self._update(healthy=self._healthy())

    def _on_battery(self, b: Any) -> None:
        rem = b.remaining_percent
        self._update(
            battery_v=float(b.voltage_v),
            battery_remaining=float(rem) / 100.0 if math.isfinite(rem) else self._state.battery_remaining,
        )

    def _on_imu(self, imu: Any) -> None:
        w = imu.angular_velocity_frd
        self._on_gyro_fields(imu.timestamp_us, w.forward_rad_s, w.right_rad_s, w.down_rad_s)

    def _on_gyro_fields(self, time_usec: int, x: float, y: float, z: float) -> None:
        """One HIGHRES_IMU's body rates (FRD) at its time_usec, from MAVSDK or the splitter."""
        now = self._clock.now()
        t = self.time_map.to_app(time_usec * 1e-6, now)
        t = max(t, self._last_gyro_t + 1e-6)  # in order, strictly increasing
        self._last_gyro_t = t
        self._last_rx_s = now
        self.stats.gyro_samples += 1
        self._gyro.publish(GyroSample(t, x, y, z))

    def _on_motors(self, msg: MavlinkMessage) -> None:
        f = json.loads(msg.fields_json)
        self._on_motor_fields(int(f["time_usec"]), int(f["active"]), f["actuator"])

    def _on_motor_fields(self, time_usec: int, active: int, actuator: Sequence[float]) -> None:
        """One ACTUATOR_OUTPUT_STATUS, from MAVSDK or the splitter."""
        u = self.motor_map.normalize(actuator[:active], self._n_rotors)
        now = self._clock.now()
        t = self.time_map.to_app(time_usec * 1e-6, now)
        t = max(t, self._last_motor_t + 1e-6)
        self._last_motor_t = t
        self._last_rx_s = now
        self.stats.motor_samples += 1
        self._motors.publish(MotorSample(t, u))

    async def _watch_link(self, inbox: Inbox) -> None:
        while True:
            await self._clock.sleep(LINK_TICK_S)
            inbox.drain()  # whatever rides along with gyro wake-ups, if the gyro stopped
            if inbox.error is not None:
                raise inbox.error  # a handler's bug: the backend's task fails, as a subscriber's would
            if self._splitter is not None and self._splitter.error is not None:
                raise self._splitter.error
            if self.time_map.boots > self.stats.autopilot_reboots:
                self.stats.autopilot_reboots = self.time_map.boots
                # A new boot forgot our message intervals (they are per boot in PX4): ask again.
                log.error("the autopilot rebooted (its clock started again); setting the stream rates again")
                self._new_boot.set()
            lost = self._clock.now() - self._last_rx_s > self.link_timeout_s
            if lost and self._link_ok:
                # After a stall of this loop the samples may be queued, not missing: let them in first.
                for _ in range(3):
                    await asyncio.sleep(0)
                inbox.drain()
                lost = self._clock.now() - self._last_rx_s > self.link_timeout_s
            if lost and self._link_ok:
                self.stats.link_losses += 1
                log.error("autopilot link lost: nothing for %.2f s", self.link_timeout_s)
                self._link_ok = False
                self._update(healthy=False, mode="unknown")  # we no longer know what PX4 flies

    def _commanded(self, mode: FlightMode, armed: bool) -> None:
        """An acknowledged command: the mode is what PX4 just accepted, before its next heartbeat says so."""
        self._mode_ack_s = self._clock.now()
        self._update(mode=mode, armed=armed)
