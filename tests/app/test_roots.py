"""The composition roots' seams: one backend-opening function, the wire run's app config, the debug stall
wired only through a ports hook, and the drone's root free of the simulator."""

from __future__ import annotations

import asyncio
import contextlib
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, cast

import pytest
from pydantic import ValidationError

from uamflight.backends import open_backends
from uamflight.backends.feetech.bus import DEFAULT_MARGIN_S
from uamflight.config import AppConfig, TelemetryConfig
from uamflight.config.app import FeetechArmsConfig, MavsdkFlightConfig, SimArmsConfig
from uamflight.debug.stall import StallGate, stall_hook
from uamflight.errors import ConfigError
from uamflight.sdnotify import SdNotify
from uamflight.service import Lifecycle


def test_the_drones_root_imports_neither_the_simulator_nor_the_debug_hooks() -> None:
    code = (
        "import sys, uamflight.app, uamflight.commands.run\n"
        "bad = [m for m in sys.modules if m in ('sim', 'uamflight_sim', 'uamflight.debug')"
        " or m.startswith(('sim.', 'uamflight_sim.', 'pybullet', 'uamflight.debug.'))]\n"
        "print(bad)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr


async def test_mixed_sim_and_real_backends_are_a_config_error(vehicle: Any) -> None:
    app = AppConfig(flight=MavsdkFlightConfig(), arms=SimArmsConfig())
    async with contextlib.AsyncExitStack() as stack:
        with pytest.raises(ConfigError):
            await open_backends(app, vehicle, stack)


@pytest.mark.sitl
async def test_the_sim_config_opens_the_in_process_world_and_its_mission_config(
    vehicle: Any, mission: Any
) -> None:
    async with contextlib.AsyncExitStack() as stack:
        be = await open_backends(AppConfig(), vehicle, stack)
        helpers = dict(be.helpers)
        for coro in helpers.values():
            coro.close()
    assert list(helpers) == ["sim.physics"]
    assert be.hold_torque is False
    from uamflight_sim.scenario import Scenario

    cx, cy, cz = Scenario().roof.center_ned_m
    assert be.mission_config(mission).approach.probe_start_ned_m == pytest.approx(
        (cx, cy, cz - mission.approach.above_roof_m)
    )


def test_the_bus_margin_defaults_to_the_drivers_and_is_bounded() -> None:
    assert FeetechArmsConfig().bus_margin_s == DEFAULT_MARGIN_S
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValidationError):
            FeetechArmsConfig(bus_margin_s=bad)


def test_the_wire_run_is_an_app_config_of_uamflight_run(tmp_path: Path) -> None:
    from uamflight_sim.inprocess.run import RunOptions
    from uamflight_sim.wire.run import WIRE_BUS_MARGIN_S, wire_app_config

    tel = TelemetryConfig(enabled=True, listen=("tcp/127.0.0.1:7999",))
    app = wire_app_config(14999, "/dev/pts/7", RunOptions(telemetry=tel, mcap_path=tmp_path / "flight.mcap"))
    assert app.flight.type == "mavsdk" and app.flight.url == "udpin://127.0.0.1:14999"
    assert app.arms.type == "feetech" and app.arms.port == "/dev/pts/7"
    assert app.arms.bus_margin_s == WIRE_BUS_MARGIN_S
    assert app.telemetry == tel and app.log_dir == str(tmp_path)
    assert AppConfig.model_validate(app.model_dump()) == app  # a config `uamflight run` would accept
    plain = wire_app_config(14999, "/dev/pts/7", RunOptions())
    assert not plain.telemetry.enabled and plain.log_dir is None


def test_the_shipped_wire_config_is_the_wire_runs_and_names_the_servo_link_sitl_serve_makes() -> None:
    from uamflight.app import load_configs
    from uamflight.config import CONFIG_DIR, load_mission
    from uamflight_sim.commands.sitl import DEFAULT_SCENARIO, DEFAULT_SERVO_LINK
    from uamflight_sim.inprocess.sitl import probe_start_ned_m
    from uamflight_sim.scenario import load_scenario
    from uamflight_sim.wire.run import WIRE_BUS_MARGIN_S

    app, _, cfg = load_configs(CONFIG_DIR / "sitl-wire.yaml")
    assert app.flight.type == "mavsdk" and app.flight.url == "udpin://127.0.0.1:14540"
    assert app.arms.type == "feetech" and app.arms.port == str(DEFAULT_SERVO_LINK)
    assert app.arms.bus_margin_s == WIRE_BUS_MARGIN_S
    # The site's approach replaces the mission file's: the probing start `sitl serve` prints for its roof.
    mission_file = load_mission(CONFIG_DIR / "mission.yaml")
    assert app.approach is not None and cfg.approach == app.approach != mission_file.approach
    above = mission_file.approach.above_roof_m
    assert cfg.approach.probe_start_ned_m == probe_start_ned_m(load_scenario(DEFAULT_SCENARIO), above)
    assert cfg.model_copy(update={"approach": mission_file.approach}) == mission_file  # nothing else


class _Clock:
    t = 0.0

    def now(self) -> float:
        return self.t


async def test_the_stall_hangs_mission_awaits_from_its_time_until_released() -> None:
    clock = _Clock()
    stalled: list[float] = []
    gate = StallGate(cast(Any, clock), 5.0, 30.0, lambda: stalled.append(clock.t))
    await gate.check()  # before at_s: passes at once
    clock.t = 5.0
    waiter = asyncio.create_task(gate.check())
    await asyncio.sleep(0.05)
    assert not waiter.done() and stalled == [5.0]
    gate.release()
    async with asyncio.timeout(1.0):
        await waiter


async def test_the_stall_ends_by_itself_after_its_wall_time() -> None:
    clock = _Clock()
    clock.t = 1.0
    gate = StallGate(cast(Any, clock), 0.0, 0.2, lambda: None)
    t0 = time.monotonic()
    await gate.check()
    assert 0.15 <= time.monotonic() - t0 < 1.0


async def test_the_stall_hook_wraps_the_ports_and_a_stop_signal_releases_it() -> None:
    clock = _Clock()
    clock.t = 2.0
    life = Lifecycle(SdNotify(environ={}))

    class Flight:
        async def connect(self) -> None:
            pass

        def state(self) -> str:
            return "inner"

    flight, m_clock = stall_hook(1.0, 60.0)(cast(Any, Flight()), cast(Any, clock), life)
    assert flight.state() == "inner" and m_clock.now() == 2.0  # type: ignore[comparison-overlap]
    assert len(life.on_stop) == 1
    connecting = asyncio.create_task(flight.connect())
    await asyncio.sleep(0.05)
    assert not connecting.done()
    life.on_stop[0]()  # what the first stop signal runs
    async with asyncio.timeout(1.0):
        await connecting
