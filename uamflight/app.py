"""Composition root on the drone: config -> backends -> `runtime.fly()`.

`uamflight run --config /etc/uamflight/flight.yaml` (the systemd service) opens the backends the config
names (`uamflight.backends.open_backends`: MAVSDK + Feetech on the RealClock), and flies the mission
with telemetry and the flight log beside it; neither of those can break the flight. `fly_config` is
that path once the backends are open; the wire SITL (`uamflight sim --wire`) goes through it too.
The service behaviour (signals, sd_notify, the ground stop) is `uamflight.service.Lifecycle`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from uamflight.backends import Backends, open_backends
from uamflight.config import AppConfig, MissionConfig, VehicleConfig, load_app, load_mission, load_vehicle
from uamflight.errors import ConfigError
from uamflight.heap import settle_heap
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.reasons import Reason
from uamflight.runtime import Outputs, PortsHook, fly, guarded, open_outputs
from uamflight.service import Lifecycle

if TYPE_CHECKING:
    from uamflight.telemetry.scene import TrueRoof

logger = logging.getLogger(__name__)

EXIT_OK, EXIT_FAILED, EXIT_ABORTED, EXIT_REFUSED = 0, 1, 3, 4
MARKER_NAME = "mission-active"
# The gyro sample's path at the end of a flight (`uamflight bench app` reads this line).
GYRO_PATH_KEYS = (
    "gyro_samples",
    "gyro_latency_p50_us",
    "gyro_latency_p99_us",
    "gyro_latency_max_us",
    "gyro_gap_max_us",
    "gyro_gap_end_ms",
)
GYRO_PATH_LOG = (
    "gyro path: %d samples, latency p50 %d us, p99 %d us, max %d us; longest gap %d us ending at %d ms"
)
RECOVERY_LAND_TIMEOUT_S = 120.0


def flight_log_path(app: AppConfig, name: str | None = None) -> Path | None:
    """Where this run's flight log goes: `name` (default: the start time's) in `app.log_dir`, if set."""
    if app.log_dir is None:
        return None
    return Path(app.log_dir) / (name or datetime.now(UTC).strftime("flight-%Y%m%d-%H%M%S.mcap"))


async def fly_config(
    app: AppConfig,
    be: Backends,
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    life: Lifecycle,
    stack: contextlib.AsyncExitStack,
    *,
    on_phase: PhaseHook | None = None,
    ports_hook: PortsHook | None = None,
    log_name: str | None = None,
    true_roof: TrueRoof | None = None,
    on_outputs: Callable[[Outputs], None] | None = None,
) -> Mission:
    """Fly `cfg` on the opened backends with the outputs `app` asks for; the flown Mission.

    `true_roof`: the world's roof for the flight log's 3-D scene (a wire SITL run knows it; the drone not).
    `on_outputs`: given the opened outputs, for a caller that reports on them once `stack` has closed them
    (the wire SITL's summary of the flight log).
    On exit (`stack`) the servos keep their torque when the mission landed (resting on the roof).
    """
    flight, clock = be.flight, be.clock
    if ports_hook is not None:
        flight, clock = ports_hook(flight, clock, life)
    mission = Mission(flight, be.arms, clock, vehicle, cfg, on_phase=life.phase_hook(on_phase))
    outputs = await open_outputs(
        mission,
        stack,
        vehicle_id=app.vehicle_id,
        telemetry=app.telemetry,
        log_path=flight_log_path(app, log_name),
        log_rotate_mb=app.log_rotate_mb,
        true_roof=true_roof,
    )
    if on_outputs is not None:
        on_outputs(outputs)
    res = await fly(mission, be.helpers, outputs=outputs, lifecycle=life)
    be.hold_torque = res.outcome == "landed"
    return mission


def _marker(state_dir: str | None) -> Path | None:
    d = state_dir or os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    return Path(d) / MARKER_NAME if d else None


def _touch(marker: Path | None) -> None:
    if marker is not None:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"pid {os.getpid()}\n")


def load_configs(config: Path) -> tuple[AppConfig, VehicleConfig, MissionConfig]:
    """The app config and the vehicle and mission files it names; the app's `approach` (the site) over
    the mission file's."""
    app = load_app(config)
    vehicle = load_vehicle(config.parent / app.vehicle_file)
    cfg = load_mission(config.parent / app.mission_file)
    if app.approach is not None:
        cfg = cfg.model_copy(update={"approach": app.approach})
    return app, vehicle, cfg


async def _main(
    configs: tuple[AppConfig, VehicleConfig, MissionConfig],
    marker: Path | None,
    recovering: bool,
    ports_hook: PortsHook | None,
) -> tuple[int, bool]:
    """(exit code, whether the run ended cleanly: the vehicle is down in a known state)."""
    life = Lifecycle()
    life.install_signals()  # first: a stop during start-up must not kill us mid-way
    app, vehicle, cfg = configs
    if recovering:
        return await _recover(app, vehicle, life)
    if await _preflight_refuses(app, vehicle, life):
        return EXIT_REFUSED, True  # nothing flew: the next start may try again
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(life.remove_signals)
        be = await open_backends(app, vehicle, stack)
        _touch(marker)  # removed after an orderly end; found at start, it means we crashed in a mission
        logger.info("heap settled: %d objects frozen", settle_heap())
        mission = await fly_config(
            app, be, vehicle, be.mission_config(cfg), life, stack, on_phase=_log_phase, ports_hook=ports_hook
        )
    res = mission.result
    logger.warning("mission %s: %s %s", res.outcome, res.reason, res.message)
    logger.warning(GYRO_PATH_LOG, *(res.pipeline.get(k, 0) for k in GYRO_PATH_KEYS))
    clean = res.outcome == "landed" or res.disarmed
    if res.outcome == "landed" or res.reason == Reason.SHUTDOWN_SIGNAL:
        return (EXIT_OK if clean else EXIT_FAILED), clean
    return (EXIT_ABORTED if res.outcome == "aborted" and clean else EXIT_FAILED), clean


async def _preflight_refuses(app: AppConfig, vehicle: VehicleConfig, life: Lifecycle) -> bool:
    """The preflight checklist (`uamflight preflight`) before anything spins up; True when it fails."""
    from uamflight.preflight.gather import run_checks

    life.notify.status("preflight checklist")
    items = await run_checks(app, vehicle)
    failed = [i for i in items if not i.ok]
    for i in failed:
        logger.error("preflight: %s %s: %s (expected %s; fix: %s)", i.group, i.name, i.value, i.expect, i.fix)
    if failed:
        names = ", ".join(f"{i.group} {i.name}" for i in failed)
        logger.error("preflight refused: %d of %d items failed; not taking off", len(failed), len(items))
        life.notify.status(f"preflight refused: {names}")
        life.notify.stopping("preflight refused")
    return bool(failed)


async def _recover(app: AppConfig, vehicle: VehicleConfig, life: Lifecycle) -> tuple[int, bool]:
    """After an unclean exit (crash, watchdog kill) never start a new mission on our own.

    Airborne: land where we are (PX4's offboard-loss failsafe may already be doing so), then disarm.
    The arms are left as they are: the vehicle may be resting on them on the roof.
    """
    logger.error("the last run did not end cleanly (crash marker): landing/disarming only, no mission")
    life.notify.status("recovery after an unclean exit: no new mission")
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(life.remove_signals)
        be = await open_backends(app, vehicle, stack)
        be.hold_torque = True  # the arms are left as they are
        flight, clock = be.flight, be.clock
        async with asyncio.TaskGroup() as tg:
            tasks = [tg.create_task(guarded(n, c), name=n) for n, c in be.helpers.items()]
            await flight.connect()
            st = flight.state()
            if st.armed and not st.landed:
                await flight.land()
                async with clock.timeout(RECOVERY_LAND_TIMEOUT_S):
                    while not flight.state().landed:
                        await clock.sleep(0.1)
            if flight.state().armed:
                await flight.disarm()
            down = not flight.state().armed
            for t in tasks:
                t.cancel()
    return (EXIT_OK if down else EXIT_FAILED), down


def loop_factory(name: str, config: Path | None = None) -> Callable[[], asyncio.AbstractEventLoop] | None:
    """The event loop `event_loop` names (None: asyncio's default). RealClock reads time.monotonic(), not
    the loop's time, so uvloop's millisecond loop clock does not coarsen the samples' stamps."""
    if name == "asyncio":
        return None
    try:
        import uvloop
    except ImportError as exc:
        raise ConfigError(
            [
                f"{config or 'app config'}: event_loop: uvloop is not installed"
                " (pip install 'uamflight[uvloop]'), or choose asyncio"
            ]
        ) from exc
    return uvloop.new_event_loop


def _log_phase(name: str, t_s: float) -> None:
    logger.warning("[%7.2f s] %s", t_s, name)


def run_app(config: Path, state_dir: str | None = None, ports_hook: PortsHook | None = None) -> int:
    """Fly one mission (or, after a crash in one, only bring the vehicle down); the exit code.

    `ports_hook` wraps the mission's ports (the CLI's hidden debug stall; nothing else sets it).
    """
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    marker = _marker(state_dir)
    recovering = marker is not None and marker.exists()
    configs = load_configs(config)  # before the loop: the app config chooses it
    event_loop = configs[0].event_loop
    logger.info("event loop: %s", event_loop)
    with asyncio.Runner(loop_factory=loop_factory(event_loop, config)) as runner:
        code, clean = runner.run(_main(configs, marker, recovering, ports_hook))
    if marker is not None and clean:
        marker.unlink(missing_ok=True)  # an orderly end: the next start may fly again
    return code
