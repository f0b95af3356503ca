"""Fixtures: the MAVLink bridge (the PyBullet world as a PX4-like autopilot) in a child process, and
`MavsdkFlight` connected to it through real MAVSDK on a free UDP port.

`arm_force` is booby-trapped for every test here: MAVSDK 4.1's arm_force() sends the kill command.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

import pytest
from mavsdk.asyncio.plugins.action import ActionAsync

from uamflight.backends.mavsdk import MavsdkFlight
from uamflight.clock import RealClock
from uamflight.config import VehicleConfig
from uamflight.config.app import MavsdkFlightConfig
from uamflight_sim.wire.process import BridgeProcess, free_udp_port
from uamflight_sim.wire.serial_relay import SerialRelay

COMMAND_TIMEOUT_S = 2.0


@pytest.fixture(autouse=True)
def no_arm_force(monkeypatch: pytest.MonkeyPatch) -> None:
    async def _forbidden(self: ActionAsync) -> None:
        raise AssertionError("Action.arm_force() called: in MAVSDK 4.1 it disarms (kill)")

    monkeypatch.setattr(ActionAsync, "arm_force", _forbidden)


@pytest.fixture
async def bridge() -> AsyncIterator[BridgeProcess]:
    b = await BridgeProcess.start(free_udp_port(), slope_deg=20.6, seed=3, extra=("--no-servo-bus",))
    try:
        yield b
    finally:
        try:
            status = (await b.stop())["status"]
        finally:
            await b.kill()
        # Whatever the test did: the kill command never went out. A bridge that cannot report its status
        # fails the test (no suppress): the booby trap above raises inside the product, whose own
        # `except Exception` could swallow it, so this count is the check that cannot be bypassed.
        assert status["arm_force_commands"] == 0, status["commands"]


@pytest.fixture
async def flight(
    bridge: BridgeProcess, vehicle: VehicleConfig, request: pytest.FixtureRequest
) -> AsyncIterator[MavsdkFlight]:
    path = getattr(request, "param", "auto")  # indirect parametrization picks the path
    relay = SerialRelay(bridge.port) if path == "serial" else None  # the direct path on a serial line
    url = f"udpin://127.0.0.1:{bridge.port}" if relay is None else f"serial://{relay.start()}:921600"
    cfg = MavsdkFlightConfig(
        url=url,
        command_timeout_s=COMMAND_TIMEOUT_S,
        connect_timeout_s=20.0,
        sample_path="auto" if relay is not None else path,
    )
    async with contextlib.AsyncExitStack() as stack:
        if relay is not None:
            stack.callback(relay.stop)
        f = await stack.enter_async_context(MavsdkFlight(cfg, vehicle, RealClock()))
        task = asyncio.create_task(f.run(), name="mavsdk.run")
        try:
            await f.connect()
            async with asyncio.timeout(10.0):  # what the preflight waits for: local position and home
                while not f.state().healthy:  # noqa: ASYNC110 (polling the backend's store)
                    await asyncio.sleep(0.05)
            yield f
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
