"""Adapters behind the ports, and `open_backends`: the ONE place that turns an app config into them.

`flight: {type: mavsdk}` + `arms: {type: feetech}` is the drone (and the wire SITL, which serves both on
loopback); `type: sim` for both is the in-process simulator (tests), found by entry point (group
`uamflight.backends`, name `sim`, in the distribution uamflight-sim), so nothing here imports it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any

from uamflight.config import AppConfig, MissionConfig, VehicleConfig
from uamflight.errors import ConfigError
from uamflight.ports import Arms, Clock, Flight


def _same_mission(cfg: MissionConfig) -> MissionConfig:
    return cfg


@dataclass
class Backends:
    """The opened Flight, Arms and Clock, and the backends' own tasks (by task name) for `runtime.fly`."""

    flight: Flight
    arms: Arms
    clock: Clock
    helpers: dict[str, Coroutine[Any, Any, object]]
    # How the backend changes the mission config (the simulator: its scenario's probing start).
    mission_config: Callable[[MissionConfig], MissionConfig] = _same_mission
    # On close the servos are released (torque off) unless this is set: landed on the roof, the vehicle
    # rests on its arms.
    hold_torque: bool = False


async def open_backends(app: AppConfig, vehicle: VehicleConfig, stack: contextlib.AsyncExitStack) -> Backends:
    """The backends `app` names, opened; `stack` closes them (also when the run fails)."""
    if app.flight.type == "sim" or app.arms.type == "sim":
        if app.flight.type != app.arms.type:
            raise ConfigError(["flight and arms must both be sim, or both real (mavsdk + feetech)"])
        from uamflight import plugins

        open_sim = plugins.load("uamflight.backends", "sim", "flight: {type: sim} (the in-process simulator)")
        opened: Backends = open_sim(vehicle, stack)
        return opened
    from uamflight.backends.feetech.arms import FeetechArms
    from uamflight.backends.feetech.bus import FeetechBus
    from uamflight.backends.mavsdk import MavsdkFlight
    from uamflight.clock import RealClock

    clock = RealClock()
    flight = await stack.enter_async_context(MavsdkFlight(app.flight, vehicle, clock))
    a = app.arms
    arms = FeetechArms(vehicle, a, clock, bus=FeetechBus(a.port, a.baud, a.retries, margin_s=a.bus_margin_s))
    be = Backends(flight, arms, clock, {})

    async def close_arms() -> None:
        await (arms.bus.close() if be.hold_torque else arms.close())

    stack.push_async_callback(close_arms)  # before open: a failed open closes the port too
    await arms.open()
    be.helpers.update({"flight.link": flight.run(), "arms.bus": arms.run()})
    return be
