"""`MavsdkFlight`: the `Flight` port over PX4 with MAVSDK 4.x (`mavsdk.asyncio`, shared notes/mavsdk.md).

Life cycle: `async with MavsdkFlight(cfg, vehicle, clock) as flight:` opens the MAVSDK link (URL from
the config), then the composition root runs `flight.run()` in its TaskGroup. `run()` owns every task
of the backend: autopilot discovery, one subscriber per telemetry stream into the latest-value store,
the setpoint forwarder and the link watchdog; cancelling it ends them all and ends the sample streams.
`connect()` (the mission's preflight) waits until every stream has delivered and the rates are set.

Setpoints. The mission's guidance task calls `set_position_ned` / `set_velocity_ned` at 20 Hz and only
while the mission is alive. MAVSDK's Offboard plugin would re-send the last setpoint at 20 Hz on its
own timer (notes section 2) and keep PX4 in offboard with a dead mission, so we never give it a
setpoint: each set_* call is forwarded as exactly one SET_POSITION_TARGET_LOCAL_NED (type masks as
MAVSDK's: 2552 position+yaw, 2503 velocity+yaw), packed by us and sent on the link the app owns with the
direct sample path (encode.py), else through MavlinkDirect; a setpoint older
than `setpoint_stale_s` when the forwarder gets to it is dropped. When set_* calls stop, nothing goes
on the wire and PX4's offboard-loss failsafe (COM_OF_LOSS_T, COM_OBL_RC_ACT) takes over. OFFBOARD is
entered with our own DO_SET_MODE (1|128, 6) over MavlinkDirect, since Offboard.start() insists on its
own stream. Never `Action.arm_force()`: in MAVSDK 4.1 it sends the kill command (it disarms).

Samples. Body rates: HIGHRES_IMU at `imu_rate_hz`; motor commands: ACTUATOR_OUTPUT_STATUS at
`motor_rate_hz` (one SET_MESSAGE_INTERVAL), normalized by `MotorMapping`. With `sample_path` direct
(auto on a udpin:// or serial:// url) the app owns the link and decodes both itself, and the pose
(LOCAL_POSITION_NED, ATTITUDE_QUATERNION; splitter.py, on a serial line serial_link.py), MAVSDK gets every
other frame and a pose frame every 0.2 s; with `mavsdk` they come through
`Telemetry.subscribe_imu` and MavlinkDirect (which
keeps time_usec). Every other stream comes through MAVSDK's sync callbacks into one inbox (inbox.py).
Both time_usec map onto the app Clock through one `AutopilotTime`. PX4's onboard streams that nothing
reads are stopped after connecting (`stop_streams`). Commands wait for the ACK under
`asyncio.timeout(command_timeout_s)`, are sent again when unanswered or rejected "for now", and raise
`FlightError` on refusal or when never answered (commands.py). The link is healthy
while any stream arrived within `link_timeout_s`; then `state().healthy` is False and the mode "unknown"
(the mission fails over).
"""

from __future__ import annotations

import asyncio
import functools
import json
import logging
import math
from collections.abc import AsyncIterator, Awaitable, Callable
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkDirectError, MavlinkMessage
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from serial import SerialException

from uamflight.backends.mavsdk.commands import command_long, with_retries
from uamflight.backends.mavsdk.conversions import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    AutopilotTime,
    MotorMapping,
)
from uamflight.backends.mavsdk.encode import SetpointEncoder
from uamflight.backends.mavsdk.executor import DaemonExecutor, install_on_running_loop
from uamflight.backends.mavsdk.inbox import Inbox
from uamflight.backends.mavsdk.release import Together, release
from uamflight.backends.mavsdk.serial_link import sample_link
from uamflight.backends.mavsdk.splitter import SampleHandlers, SampleLink
from uamflight.backends.mavsdk.telemetry import READY_NEEDS, Rates, Stats, TelemetryStore, route_mavsdk_log
from uamflight.backends.px4_modes import PX4_MAIN_OFFBOARD
from uamflight.config.app import MavsdkFlightConfig
from uamflight.config.px4_streams import UNUSED_ONBOARD_STREAMS
from uamflight.config.vehicle import VehicleConfig
from uamflight.errors import FlightError
from uamflight.ports import Clock, GyroSample, MotorSample, Vec3, VehicleState
from uamflight.streams import FanOut

if TYPE_CHECKING:
    from uamflight.ports import Flight

log = logging.getLogger(__name__)
T = TypeVar("T")
MAV_CMD_DO_SET_MODE, MAV_CMD_SET_MESSAGE_INTERVAL = 176, 511
MSG_HEARTBEAT, MSG_ACTUATOR_OUTPUT_STATUS = 0, 375
MASK_POSITION_YAW, MASK_VELOCITY_YAW = 2552, 2503
#: A non-gyro message waits at most this long for the next gyro wake-up before it wakes the loop itself.
INBOX_LAZY_WAKE_S = 0.01
MAV_FRAME_LOCAL_NED = 1


class MavsdkFlight(TelemetryStore):
    def __init__(
        self,
        cfg: MavsdkFlightConfig,
        vehicle: VehicleConfig,
        clock: Clock,
        *,
        motor_map: MotorMapping | None = None,
        rates: Rates | None = None,
        link_timeout_s: float = 0.5,
        setpoint_stale_s: float = 0.5,
    ) -> None:
        self.cfg = cfg
        self._clock = clock
        self._n_rotors = len(vehicle.rotors)
        self.motor_map = motor_map or MotorMapping()
        self.rates = rates or Rates()
        self.link_timeout_s = link_timeout_s
        self.setpoint_stale_s = setpoint_stale_s
        self.time_map = AutopilotTime()
        self.stats = Stats()
        self._gyro: FanOut[GyroSample] = FanOut()
        self._motors: FanOut[MotorSample] = FanOut()
        self._mavsdk: Mavsdk | None = None
        self._executor: DaemonExecutor | None = None
        self._splitter: SampleLink | None = None
        self._system: Any = None  # the autopilot's mavsdk System once run() found it (preflight reads it)
        self._tel: TelemetryAsync | None = None
        self._action: ActionAsync | None = None
        self._direct: MavlinkDirectAsync | None = None
        self._ready = asyncio.Event()
        self._new_boot = asyncio.Event()
        self._seen: set[str] = set()
        self._sp: tuple[int, Vec3, float, float] | None = None  # (type mask, vector, yaw, t set)
        self._sp_event = asyncio.Event()
        self._state = VehicleState(
            0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), False, True, "unknown", healthy=False
        )
        self._local_ok = self._home_ok = False
        self._link_ok = False
        self._last_rx_s = -math.inf
        self._mode_ack_s = -math.inf
        self._last_gyro_t = self._last_motor_t = -math.inf

    # --- life cycle -----------------------------------------------------------------------------------
    async def open(self) -> None:
        route_mavsdk_log()
        cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        self._encoder = SetpointEncoder(cfg.system_id, cfg.component_id)  # as MAVSDK itself
        # MAVSDK calls that never return must not hang the loop's shutdown, nor be freed under (close()).
        self._executor = install_on_running_loop()
        url = self.cfg.url
        direct = self.cfg.direct_samples  # only then a link of the app's own (built, not opened, here)
        handlers = SampleHandlers(
            self._on_gyro_fields, self._on_motor_fields, self._on_position_fields, self._on_attitude_fields
        )
        link = sample_link(url, handlers) if direct else None
        if link is not None:
            self._splitter = link
            try:
                url = link.open(asyncio.get_running_loop())
            except (OSError, SerialException, ValueError) as exc:
                self._splitter = None
                raise FlightError(f"cannot open the autopilot link {self.cfg.url}: {exc}") from exc
        self._mavsdk = Mavsdk(cfg)
        try:
            async with asyncio.timeout(self.cfg.connect_timeout_s):
                await self._mavsdk.add_any_connection(url)
        except (MavsdkConnectionError, TimeoutError) as exc:
            self.close()
            raise FlightError(f"cannot open the autopilot link {self.cfg.url}: {exc}") from exc

    def close(self) -> None:
        instance, self._mavsdk = self._mavsdk, None
        if instance is not None:
            # Not destroy(): a call may still be inside MAVSDK. Our plugins and System go with the instance,
            # freed in order in one thread (release.py), not by whichever thread drops their last reference.
            plugins = [p for p in (self._tel, self._action, self._direct) if p is not None]
            system = getattr(self._system, "_system", None)  # the sync System under mavsdk.asyncio's
            parts = [*plugins, *([system] if system is not None else []), instance]
            release(Together(*parts), self._executor)
        if self._splitter is not None:
            self._splitter.close()
            self._splitter = None

    async def __aenter__(self) -> Self:
        await self.open()
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    async def run(self) -> None:
        """Every backend task; returns only by cancellation. Ends the gyro/motor streams on exit."""
        if self._mavsdk is None:
            raise FlightError("MavsdkFlight.run() before open()")
        try:
            system = await self._mavsdk.first_autopilot(timeout_s=-1.0)
            if system is None:
                raise FlightError("the MAVSDK link closed before an autopilot appeared")
            self._system = system
            tel, direct = TelemetryAsync(system), MavlinkDirectAsync(system)
            # Action asks for EXTENDED_SYS_STATE at 1 Hz when built: build it before we set our rates.
            self._tel, self._action, self._direct = tel, ActionAsync(system), direct
            inbox = Inbox(asyncio.get_running_loop(), lazy_wake_s=INBOX_LAZY_WAKE_S)
            handles = self._subscribe_all(inbox, tel, direct, samples=self._splitter is None)
            try:
                async with asyncio.TaskGroup() as tg:
                    tg.create_task(self._forward_setpoints(), name="mavsdk.setpoints")
                    tg.create_task(self._watch_link(inbox), name="mavsdk.link")
                    while True:  # once, and again after each reboot of the autopilot
                        await self._set_rates()
                        await self._new_boot.wait()
                        self._new_boot.clear()
            finally:
                for unsubscribe, handle in handles:
                    unsubscribe(handle)
        finally:
            self._gyro.close()
            self._motors.close()

    async def _set_rates(self) -> None:
        tel = self._tel
        assert tel is not None
        asks: list[tuple[str, Callable[[], Awaitable[Any]]]] = [
            ("imu", lambda: tel.set_rate_imu(self.cfg.imu_rate_hz)),
            ("position", lambda: tel.set_rate_position_velocity_ned(self.rates.position_hz)),
            ("attitude", lambda: tel.set_rate_attitude_quaternion(self.rates.attitude_hz)),
            ("landed", lambda: tel.set_rate_landed_state(self.rates.landed_hz)),
            ("motors", lambda: self._set_interval(MSG_ACTUATOR_OUTPUT_STATUS, self.cfg.motor_rate_hz)),
            ("heartbeat", lambda: self._set_interval(MSG_HEARTBEAT, self.rates.heartbeat_hz)),
        ]
        for name, aw in asks:
            try:
                await self._command(name + " rate", aw)
            except FlightError as exc:
                # The heartbeat rate is a nicety; a stream we need at its rate is not.
                log.warning("%s", exc)
                if name != "heartbeat":
                    self.stats.rate_errors.append(str(exc))
        self._seen.add("rates")
        self._maybe_ready()
        await self._stop_streams()

    async def _stop_streams(self) -> None:
        """Stop the streams nobody reads (`stop_streams`), after ready: a slow answer delays nothing."""
        stopped: list[str] = []
        not_streamed: list[str] = []
        unanswered: list[str] = []
        for name in self.cfg.stop_streams:
            try:
                await self._command(
                    f"stop {name}",
                    functools.partial(
                        self._send_command,
                        f"stop {name}",
                        MAV_CMD_SET_MESSAGE_INTERVAL,
                        UNUSED_ONBOARD_STREAMS[name],
                        -1,
                    ),
                )
                stopped.append(name)
            except FlightError as exc:
                # refused (UNSUPPORTED: this autopilot has no such stream) or no answer: it may still stream
                (unanswered if isinstance(exc.__cause__, TimeoutError) else not_streamed).append(name)
        self.stats.streams_stopped = tuple(stopped)
        log.info(
            "streams stopped: %s; not streamed here: %s; no answer: %s",
            ", ".join(stopped) or "-",
            ", ".join(not_streamed) or "-",
            ", ".join(unanswered) or "-",
        )

    async def _set_interval(self, msg_id: int, rate_hz: float) -> None:
        await self._send_command(
            f"message {msg_id} interval", MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate_hz
        )

    # --- setpoints ------------------------------------------------------------------------------------
    def _setpoint(self, mask: int, v: Vec3, yaw_rad: float) -> None:
        vals = (float(v[0]), float(v[1]), float(v[2]), float(yaw_rad))
        if not all(math.isfinite(x) for x in vals):
            raise FlightError(f"setpoint must be finite, got {v!r}, yaw {yaw_rad!r}")
        self._sp = (mask, (vals[0], vals[1], vals[2]), vals[3], self._clock.now())
        self._sp_event.set()

    def set_position_ned(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        self._setpoint(MASK_POSITION_YAW, pos_ned_m, yaw_rad)

    def set_velocity_ned(self, vel_ned_m_s: Vec3, yaw_rad: float) -> None:
        self._setpoint(MASK_VELOCITY_YAW, vel_ned_m_s, yaw_rad)

    async def _forward_setpoints(self) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED per set_* call; bursts coalesce to the latest."""
        min_gap_s = 0.5 / self.cfg.setpoint_rate_hz  # at most twice the configured rate
        last_sent = -math.inf
        while True:
            await self._sp_event.wait()
            self._sp_event.clear()
            wait = last_sent + min_gap_s - self._clock.now()
            if wait > 0:
                await self._clock.sleep(wait)
                self._sp_event.clear()  # whatever came meanwhile is in self._sp
            sp = self._sp
            if sp is None or self._direct is None:
                continue
            mask, v, yaw, t_set = sp
            if self._clock.now() - t_set > self.setpoint_stale_s:
                self.stats.setpoints_stale += 1  # the mission stalled: let PX4's failsafe decide
                continue
            pos = v if mask == MASK_POSITION_YAW else (0.0, 0.0, 0.0)
            vel = v if mask == MASK_VELOCITY_YAW else (0.0, 0.0, 0.0)
            if self._splitter is not None:  # our own link: the frame packed here (encode.py says why)
                last_sent = self._clock.now()
                if self._splitter.send_to_autopilot(self._encoder.frame(mask, pos, vel, yaw)):
                    self.stats.setpoints_sent += 1
                else:
                    self.stats.setpoint_errors += 1  # like a lost datagram: the next tick sends a fresh one
                continue
            fields = {
                "time_boot_ms": 0,
                "target_system": 1,
                "target_component": 1,
                "coordinate_frame": MAV_FRAME_LOCAL_NED,
                "type_mask": mask,
                "x": pos[0],
                "y": pos[1],
                "z": pos[2],
                "vx": vel[0],
                "vy": vel[1],
                "vz": vel[2],
                "afx": 0.0,
                "afy": 0.0,
                "afz": 0.0,
                "yaw": yaw,
                "yaw_rate": 0.0,
            }
            msg = MavlinkMessage("SET_POSITION_TARGET_LOCAL_NED", 0, 0, 1, 1, json.dumps(fields))
            last_sent = self._clock.now()
            try:
                async with asyncio.timeout(self.cfg.command_timeout_s):
                    await self._direct.send_message(msg)
                self.stats.setpoints_sent += 1
            except (MavlinkDirectError, TimeoutError) as exc:
                self.stats.setpoint_errors += 1  # like a lost datagram: the next tick sends a fresh one
                log.debug("setpoint not sent: %s", exc)

    # --- commands -------------------------------------------------------------------------------------
    async def _command(self, what: str, make: Callable[[], Awaitable[T]]) -> T:
        cfg = self.cfg
        return await with_retries(
            what, make, cfg.command_timeout_s, cfg.command_retries, self._clock, self.stats
        )

    async def _send_command(self, what: str, command: int, *params: float) -> None:
        if self._direct is None:
            raise FlightError("not connected to an autopilot")
        await command_long(self._direct, what, command, *params)

    def _plugins(self) -> ActionAsync:
        if self._action is None:
            raise FlightError("not connected to an autopilot")
        return self._action

    async def connect(self) -> None:
        try:
            async with asyncio.timeout(self.cfg.connect_timeout_s):
                await self._ready.wait()
        except TimeoutError as exc:
            missing = sorted(READY_NEEDS - self._seen)
            raise FlightError(
                f"autopilot on {self.cfg.url} not ready in {self.cfg.connect_timeout_s:g} s "
                f"(waiting for {', '.join(missing)})"
            ) from exc
        if self.stats.rate_errors:
            raise FlightError("autopilot refused stream rates: " + "; ".join(self.stats.rate_errors))

    async def arm(self) -> None:
        await self._command("arm", self._plugins().arm)
        self._commanded("hold", True)

    async def disarm(self) -> None:
        await self._command("disarm", self._plugins().disarm)
        self._commanded("disarmed", False)

    async def takeoff(self, altitude_m: float) -> None:
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= 100.0):
            raise FlightError(f"takeoff refused: altitude {altitude_m!r} m")
        action = self._plugins()
        await self._command("set takeoff altitude", lambda: action.set_takeoff_altitude(float(altitude_m)))
        await self._command("takeoff", action.takeoff)
        self._commanded("takeoff", True)

    async def start_offboard(self) -> None:
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self._state.armed else 0)
        await self._command(
            "offboard",
            lambda: self._send_command("offboard", MAV_CMD_DO_SET_MODE, base, PX4_MAIN_OFFBOARD, 0),
        )
        self._commanded("offboard", True)

    async def stop_offboard(self) -> None:
        await self.hold()

    async def hold(self) -> None:
        await self._command("hold", self._plugins().hold)
        self._commanded("hold", self._state.armed)

    async def land(self) -> None:
        await self._command("land", self._plugins().land)
        self._commanded("land", True)

    async def kill(self) -> None:
        """Motors off now, in the air too (Action.kill: ARM_DISARM 0 with 21196). Operator command only."""
        await self._command("kill", self._plugins().kill)
        self._commanded("disarmed", False)

    # --- the port's reads -----------------------------------------------------------------------------
    def state(self) -> VehicleState:
        return self._state

    def gyro(self) -> AsyncIterator[GyroSample]:
        return self._gyro.subscribe()

    def motors(self) -> AsyncIterator[MotorSample]:
        return self._motors.subscribe()

    @property
    def ready(self) -> bool:
        return self._ready.is_set()

    @property
    def system(self) -> Any:
        """The autopilot's MAVSDK System (None before run() found it): for reads outside the port."""
        return self._system


if TYPE_CHECKING:

    def _implements_the_port(flight: MavsdkFlight) -> Flight:
        return flight  # mypy checks MavsdkFlight against the Flight protocol here
