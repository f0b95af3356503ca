"""The mission over the wire loses the autopilot link mid-flight and ends safely (DESIGN.md section 7)."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from uamflight.backends.feetech.arms import FeetechArms
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.mavsdk import MavsdkFlight
from uamflight.clock import RealClock
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.config.app import FeetechArmsConfig, MavsdkFlightConfig
from uamflight.mission.runner import Mission
from uamflight_sim.wire.process import BridgeProcess, free_udp_port
from uamflight_sim.wire.run import WIRE_BUS_MARGIN_S

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


async def test_link_lost_in_flight_mission_fails_over_and_px4_lands(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    port = free_udp_port()
    bridge = await BridgeProcess.start(port, slope_deg=20.6, seed=5)
    clock = RealClock()
    flight = MavsdkFlight(
        MavsdkFlightConfig(url=f"udpin://127.0.0.1:{port}", command_timeout_s=2.0), vehicle, clock
    )
    arms_cfg = FeetechArmsConfig(port=bridge.pty)
    arms = FeetechArms(
        vehicle,
        arms_cfg,
        clock,
        bus=FeetechBus(bridge.pty, arms_cfg.baud, arms_cfg.retries, margin_s=WIRE_BUS_MARGIN_S),
    )
    cut: list[asyncio.Task[None]] = []

    def on_phase(name: str, _t: float) -> None:
        if name == "approach" and not cut:
            cut.append(asyncio.create_task(bridge.set_link(False)))  # the radio dies on the way to the roof

    m = Mission(flight, arms, clock, vehicle, mission, on_phase=on_phase)
    try:
        async with asyncio.timeout(90.0), flight, arms, asyncio.TaskGroup() as tg:
            backends = [tg.create_task(flight.run()), tg.create_task(arms.run())]
            await m.run()
            for t in backends:
                t.cancel()
        res = m.result
        names = [p.name for p in res.phases]
        assert cut and "approach" in names and "failsafe" in names, names
        # The mission aborts on the LinkError, and its own safe ending (land in place) cannot reach an
        # autopilot that no longer answers: it says so with `failed`, the one outcome that admits it could
        # not bring the vehicle down itself (campaign.expect.unsafe_ending counts it as unsafe). That the
        # vehicle still ends down is the autopilot's failsafe, checked below, not the mission's doing.
        assert (res.outcome, res.reason) == ("failed", "link_error"), res
        assert (
            "the safe ending failed too" in res.message and "no answer from the autopilot" in res.message
        ), res.message
        assert not res.touched_down
        # The autopilot, with no setpoints and no link, lands and disarms on its own failsafe.
        async with asyncio.timeout(30.0):
            while True:
                st = await bridge.status()
                if st["landed"] and not st["armed"]:
                    break
                await asyncio.sleep(0.2)
        # Not `mode == "disarmed"`: every disarm sets it. The latch is set only while the autopilot is in its
        # offboard-loss failsafe and cleared by any later arm/land/takeoff command, so it proves that PX4's
        # failsafe, not a command of the mission, did the landing.
        assert st["failsafe_latched"] is True, st
        assert st["arm_force_commands"] == 0
    finally:
        with contextlib.suppress(Exception):
            await bridge.stop()
        await bridge.kill()
