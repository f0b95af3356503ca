"""The preflight checklist's measurements: the autopilot, the servo bus, this computer.

Each part opens what the app config names (the very backends `uamflight run` flies with), reads, and
closes it again; a part that cannot reach its device says why in its readings instead of raising.
The servos are left with torque off, as they are before a flight.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING

from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.arms import steps_to_joint_rad
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.clock import RealClock
from uamflight.config import AppConfig, VehicleConfig
from uamflight.config.app import FeetechArmsConfig, MavsdkFlightConfig
from uamflight.config.vehicle import ARM_SIDES, ServoConfig
from uamflight.errors import FlightError, UamError
from uamflight.ports import Clock
from uamflight.preflight.checks import (
    PARAM_RULES,
    AutopilotReadings,
    BusReadings,
    Item,
    ServoReading,
    SystemReadings,
    autopilot_items,
    servo_items,
    system_items,
)

if TYPE_CHECKING:
    from uamflight.backends.mavsdk import MavsdkFlight

RATE_WINDOW_S = 2.0  # streams counted this long after the rates were set


async def measure_autopilot(cfg: MavsdkFlightConfig, vehicle: VehicleConfig) -> AutopilotReadings:
    from uamflight.backends.mavsdk import MavsdkFlight

    clock = RealClock()
    flight = MavsdkFlight(cfg, vehicle, clock)
    try:
        await flight.open()
    except FlightError as exc:
        return AutopilotReadings(cfg.url, False, str(exc))
    try:
        async with asyncio.TaskGroup() as tg:
            link = tg.create_task(flight.run(), name="preflight.mavsdk")
            try:
                return await _read_autopilot(flight, cfg, clock)
            finally:
                link.cancel()
    finally:
        flight.close()


async def _read_autopilot(flight: MavsdkFlight, cfg: MavsdkFlightConfig, clock: Clock) -> AutopilotReadings:
    from uamflight.backends.mavsdk.autopilot_info import firmware_version, read_params

    try:
        await flight.connect()
    except FlightError as exc:
        return AutopilotReadings(cfg.url, False, str(exc))
    s = flight.stats
    counts0 = (s.gyro_samples, s.motor_samples, s.attitude_samples)
    t0 = clock.now()  # the backend's clock: the streams arrive in it, whatever the autopilot's says
    await clock.sleep(RATE_WINDOW_S)
    dt = clock.now() - t0
    counts = (s.gyro_samples, s.motor_samples, s.attitude_samples)
    rates = {k: (b - a) / dt for k, a, b in zip(("imu", "motors", "attitude"), counts0, counts, strict=True)}
    ints = [n for n, (is_int, _, _) in PARAM_RULES.items() if is_int]
    floats = [n for n, (is_int, _, _) in PARAM_RULES.items() if not is_int]
    params = await read_params(flight.system, ints, floats, cfg.command_timeout_s)
    fw = await firmware_version(flight.system, cfg.command_timeout_s)
    st = flight.state()
    return AutopilotReadings(
        cfg.url,
        True,
        firmware=fw,
        params=params,
        rates_hz=rates,
        position_ok=st.healthy,
        armed=st.armed,
        landed=st.landed,
    )


async def measure_servos(cfg: FeetechArmsConfig, vehicle: VehicleConfig) -> BusReadings:
    bus = FeetechBus(cfg.port, cfg.baud, cfg.retries, cfg.bus_margin_s)
    try:
        await bus.open()
    except UamError as exc:
        return BusReadings(cfg.port, False, str(exc))
    out: dict[int, ServoReading] = {}
    try:
        for side in ARM_SIDES:
            for servo in vehicle.arms[side].servos:
                try:
                    out[servo.id] = await _read_servo(bus, servo.id, servo)
                except UamError:
                    out[servo.id] = ServoReading(servo.id, False)
    finally:
        await bus.close()
    return BusReadings(cfg.port, True, servos=out)


async def _read_servo(bus: FeetechBus, sid: int, servo: ServoConfig) -> ServoReading:
    model = await bus.read_register(sid, regs.MODEL_NUMBER)
    volt = await bus.read_register(sid, regs.PRESENT_VOLTAGE) / 10.0
    vmin = await bus.read_register(sid, regs.MIN_VOLTAGE) / 10.0
    vmax = await bus.read_register(sid, regs.MAX_VOLTAGE) / 10.0
    temp = float(await bus.read_register(sid, regs.PRESENT_TEMPERATURE))
    tmax = float(await bus.read_register(sid, regs.MAX_TEMPERATURE))
    steps = await bus.read_register(sid, regs.PRESENT_POSITION)
    # Torque on holds where it stands (goal = present first, or it would jump to an old goal), then off.
    await bus.write_register(sid, regs.GOAL_POSITION, steps)
    await bus.write_register(sid, regs.TORQUE_ENABLE, 1)
    on = await bus.read_register(sid, regs.TORQUE_ENABLE)
    await bus.write_register(sid, regs.TORQUE_ENABLE, 0)
    off = await bus.read_register(sid, regs.TORQUE_ENABLE)
    return ServoReading(
        sid,
        True,
        model=model,
        voltage_v=volt,
        voltage_range_v=(vmin, vmax),
        temperature_c=temp,
        max_temperature_c=tmax,
        torque_toggles=on == 1 and off == 0,
        q_rad=steps_to_joint_rad(steps, servo),
    )


def measure_system(app: AppConfig) -> SystemReadings:
    """Blocking (Zenoh's listener, the disk): run it in a thread."""
    zenoh: list[tuple[str, str]] = []
    if app.telemetry.enabled:
        from uamflight.telemetry.session import open_session, zenoh_config

        for endpoint in app.telemetry.listen:
            try:
                session = open_session(zenoh_config(listen=(endpoint,)), (), 1.0)
            except Exception as exc:  # Zenoh's own errors, a malformed endpoint: the item says which
                zenoh.append((endpoint, f"{type(exc).__name__}: {exc}"))
            else:
                session.close()  # type: ignore[no-untyped-call]
                zenoh.append((endpoint, ""))
    free_mb, why = None, ""
    if app.log_dir is not None:
        d = Path(app.log_dir)
        # Not made here (a check changes nothing): where it does not exist yet, the flight makes it in
        # its nearest existing parent, which must then be writable.
        there = next((p for p in (d, *d.absolute().parents) if p.exists()), Path("/"))
        try:
            if not there.is_dir() or not os.access(there, os.W_OK):
                why = f"{there} is not a writable directory"
            free_mb = shutil.disk_usage(there).free / 1e6
        except OSError as exc:
            why = f"{there}: {exc.strerror or exc}"
    # The wall clock itself is the item checked (flight logs are named and stamped by it), not a timer.
    return SystemReadings(zenoh, app.log_dir, free_mb, why, time.time())


async def run_checks(app: AppConfig, vehicle: VehicleConfig) -> list[Item]:
    """The whole checklist for `app` (its flight and arms backends, telemetry and log dir)."""
    from uamflight.backends.feetech.registers import MODEL_NUMBERS

    items: list[Item] = []
    if isinstance(app.flight, MavsdkFlightConfig):
        ap = await measure_autopilot(app.flight, vehicle)
        items += autopilot_items(ap, app.flight.imu_rate_hz, app.flight.motor_rate_hz)
    if isinstance(app.arms, FeetechArmsConfig):
        items += servo_items(await measure_servos(app.arms, vehicle), vehicle, MODEL_NUMBERS)
    items += system_items(await asyncio.to_thread(measure_system, app), app.telemetry.enabled)
    return items
