"""Composition root of a wire-level SITL run (`uamflight sim --wire`): the drone's code path on a simulator.

The world (uamflight_sim.wire.server) runs in real time in a child process: a PX4-like autopilot on
MAVLink/UDP
and six servos on a pty. This process runs what the drone runs: an app config with `flight: mavsdk` on
the bridge's UDP port and `arms: feetech` on its pty, opened by `uamflight.backends.open_backends` and
flown by `uamflight.app.fly_config` (real MAVSDK, the real serial driver, RealClock; telemetry and the
flight log as `uamflight run` has them). Only the mission config comes from the scenario. At the end the
child hands over its ground truth, and the report is `uamflight_sim.inprocess.run.summarize`'s, so `--json`
is the same.

Times in the report are on the autopilot's clock (sim time), like `uamflight sim`: the app's RealClock
times are shifted by the offset the backend measured between the two clocks (`AutopilotTime`). The
flight log and telemetry stay on the app's clock (`wire.clock_offset_s` in the summary maps them).
"""

from __future__ import annotations

import asyncio
import contextlib
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import yaml

from uamflight.app import fly_config
from uamflight.backends import open_backends
from uamflight.backends.mavsdk import MavsdkFlight, Stats
from uamflight.clock import wall_time_s
from uamflight.config import (
    CONFIG_DIR,
    AppConfig,
    MissionConfig,
    TelemetryConfig,
    VehicleConfig,
    load_mission,
    load_vehicle,
)
from uamflight.config.app import FeetechArmsConfig, MavsdkFlightConfig
from uamflight.errors import UamError
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.reasons import Reason
from uamflight.runtime import Outputs
from uamflight.service import Lifecycle
from uamflight.telemetry.scene import TrueRoof
from uamflight_sim.inprocess.run import (
    ContactEpisodes,
    RunOptions,
    SimReport,
    build_scenario,
    mission_for,
    summarize,
)
from uamflight_sim.inprocess.sitl import override_mission
from uamflight_sim.scenario import Scenario
from uamflight_sim.wire.companion import (
    CommandFlood,
    CompanionFault,
    Injected,
    Injector,
    LogFull,
    Watch,
    World,
    point_link,
)
from uamflight_sim.wire.process import BridgeProcess, free_tcp_port, free_udp_port

# The servos are a Python thread in a busy child process, not a servo 1 m of cable away, and on a loaded
# 2-core machine either process is descheduled for 30-100 ms now and then (measured): a reply can then
# be that late, so the bus gets far more slack than DEFAULT_MARGIN_S (4 ms, sized for a real adapter).
WIRE_BUS_MARGIN_S = 0.25


def _shift_result(result: MissionResult, offset_s: float) -> None:
    """App-clock times -> autopilot (sim) time, in place."""
    for ph in result.phases:
        ph.start_s -= offset_s
        if ph.end_s is not None:
            ph.end_s -= offset_s
    for c in result.contacts:
        c.t_s -= offset_s
        c.onset_t_s -= offset_s
        if c.confirmed_t_s is not None:
            c.confirmed_t_s -= offset_s
    for r in result.rejected:
        r.t_s -= offset_s


@dataclass
class _Flown:
    mission: Mission | None  # None when the backends never opened
    flight: MavsdkFlight | None
    offset_s: float
    error: Reason | None
    injected: tuple[Injected, ...] = ()  # the companion faults as they happened (app clock)
    log: dict[str, Any] | None = None  # the flight log's summary (`LogStats.summary`), when one was kept
    telemetry: dict[str, Any] | None = None  # the publisher's counters, when telemetry was on


def wire_app_config(port: int, pty: str, options: RunOptions) -> AppConfig:
    """The app config of a wire run: `uamflight run`'s mavsdk + feetech backends on the bridge's ports."""
    mcap = options.mcap_path
    return AppConfig(
        vehicle_id=options.vehicle_id,
        flight=MavsdkFlightConfig(url=f"udpin://127.0.0.1:{port}"),
        arms=FeetechArmsConfig(port=pty, bus_margin_s=WIRE_BUS_MARGIN_S),
        telemetry=options.telemetry if options.telemetry is not None else TelemetryConfig(),
        log_dir=None if mcap is None else str(mcap.parent),
    )


async def _fly_wire(
    app: AppConfig,
    vehicle: VehicleConfig,
    mission_cfg: MissionConfig,
    live: PhaseHook | None,
    max_wall_s: float,
    options: RunOptions,
    true_roof: TrueRoof | None = None,
    faults_hook: PhaseHook | None = None,
) -> _Flown:
    life = Lifecycle()
    t_start = asyncio.get_running_loop().time()  # the bridge's sim time is ~0 now: until a sample tells
    flown = _Flown(None, None, t_start, None)
    outputs: list[Outputs] = []

    def offset() -> float:
        tm = None if flown.flight is None else flown.flight.time_map.offset_s
        return tm if tm is not None else t_start

    def on_phase(name: str, t_s: float) -> None:
        if faults_hook is not None:
            faults_hook(name, t_s)
        if live is not None:
            live(name, t_s - offset())

    try:
        async with asyncio.timeout(max_wall_s), contextlib.AsyncExitStack() as stack:
            if options.service:
                life.install_signals()
                stack.callback(life.remove_signals)
            be = await open_backends(app, vehicle, stack)
            flown.flight = cast(MavsdkFlight, be.flight)
            log_name = None if options.mcap_path is None else options.mcap_path.name
            flown.mission = await fly_config(
                app,
                be,
                vehicle,
                mission_cfg,
                life,
                stack,
                on_phase=on_phase,
                ports_hook=options.ports_hook,
                log_name=log_name,
                true_roof=true_roof,
                on_outputs=outputs.append,
            )
    except* TimeoutError:
        flown.error = Reason.WALL_TIME_EXCEEDED
    except* UamError as eg:
        # The error's own reason, as the mission reports it. Only a ConfigError has none, and the wire run
        # validated the config it built itself before the world started.
        error: Reason = getattr(eg.exceptions[0], "reason", Reason.LINK_ERROR)
        flown.error = error
    flown.offset_s = offset()
    if outputs and outputs[0].log is not None:  # stopped with the stack: its final counts are in
        flown.log = outputs[0].log.stats.summary()
    if outputs and outputs[0].publisher is not None:
        st = outputs[0].publisher.stats
        flown.telemetry = {
            "commands_refused": st.commands_refused,
            "commands_handled": st.commands_handled,
            "commands_dropped": st.commands_dropped,
            "published": sum(st.published.values()),
            "dropped": sum(st.dropped.values()),
        }
    return flown


def run_wire(
    *,
    scenario: str | Path | Scenario | None = None,
    slope_deg: float | None = None,
    roof_heading_deg: float | None = None,
    seed: int | None = None,
    mode_3d: str | None = None,
    vehicle_path: str | Path = CONFIG_DIR / "vehicle.yaml",
    mission_path: str | Path = CONFIG_DIR / "mission.yaml",
    max_wall_s: float = 600.0,
    live: PhaseHook | None = None,
    port: int | None = None,
    options: RunOptions | None = None,
    companion: Sequence[CompanionFault] = (),
    mission_overrides: Mapping[str, Any] | None = None,
    watch: Watch | None = None,
) -> SimReport:
    """One wire-level mission; `companion`: faults of the app's own computer (`wire.companion`);
    `watch`: a resource sampler beside the flight (the soak)."""
    options = options if options is not None else RunOptions()
    sc = build_scenario(scenario, slope_deg, roof_heading_deg, seed)
    cfg = mission_for(sc, override_mission(load_mission(mission_path), mission_overrides or {}), mode_3d)
    vehicle = load_vehicle(vehicle_path)
    t0 = wall_time_s()
    with tempfile.TemporaryDirectory(prefix="uamflight-wire-") as tmp:
        sc_path = Path(tmp) / "scenario.yaml"
        sc_path.write_text(yaml.safe_dump(sc.model_dump(mode="json")))
        flown, truth = asyncio.run(
            _run(sc_path, Path(vehicle_path), vehicle, cfg, live, max_wall_s, port, options, companion, watch)
        )
    wall = wall_time_s() - t0
    result = flown.mission.result if flown.mission is not None else MissionResult()
    # The app's map is to the autopilot's boot clock; after a reboot that counts from the new boot, not
    # from the world's start (sim time): add the boot's sim time back.
    offset_s = flown.offset_s - float(truth["status"].get("boot_s", 0.0))
    # The mission's end on the app's clock: the flight log's last state is sampled after it (the world
    # runs on until it is stopped, so the summary's sim_time_s is later).
    end_app_s = max((p.end_s if p.end_s is not None else p.start_s for p in result.phases), default=None)
    _shift_result(result, offset_s)
    if flown.error is not None:
        result.outcome, result.reason = "failed", flown.error
    roof = SimpleNamespace(**truth["roof"])
    gt = SimpleNamespace(
        t_s=truth["t_s"], pos_ned_m=tuple(truth["pos_ned_m"]), q_wxyz=tuple(truth["q_wxyz"]), roof=roof
    )
    episodes = ContactEpisodes(onsets={k: list(v) for k, v in truth["onsets"].items()})
    summary = summarize(sc, result, episodes, gt, wall)
    if flown.log is not None:
        summary["flight_log"] = flown.log
    if flown.telemetry is not None:
        summary["telemetry"] = flown.telemetry
    if companion:
        summary["companion"] = [
            {
                "kind": i.kind,
                "start_s": i.start_s - offset_s,
                "end_s": None if i.end_s is None else i.end_s - offset_s,
                "note": i.note,
            }
            for i in flown.injected
        ]
    stats = flown.flight.stats if flown.flight is not None else Stats()
    summary["wire"] = {
        "gyro_samples": stats.gyro_samples,
        "motor_samples": stats.motor_samples,
        "setpoints_sent": stats.setpoints_sent,
        "setpoints_stale": stats.setpoints_stale,
        "link_losses": stats.link_losses,
        "autopilot_reboots": stats.autopilot_reboots,
        "bridge_slip_s": truth["status"]["slip_s"],
        "bridge_max_lag_s": truth["status"]["max_lag_s"],
        "arm_force_commands": truth["status"]["arm_force_commands"],
        "datagrams_lost": truth["status"].get("datagrams_lost", 0),
        # the longest wait between two setpoints at the world while armed, and its end on the app's clock
        # (a failsafe for an old setpoint: the stream's gap, not the autopilot's lag)
        "setpoint_gap_max_s": truth["status"].get("setpoint_gap_max_s", 0.0),
        "setpoint_gap_max_end_app_s": (
            None
            if truth["status"].get("setpoint_gap_max_end_s") is None
            else truth["status"]["setpoint_gap_max_end_s"] + offset_s
        ),
        # the world's servo thread: how promptly it answered (a silent bus is the servos' or the app's?)
        "servo_bus": truth["status"].get("servo_bus"),
        # app clock - autopilot clock [s]: the flight log and telemetry are stamped on the app's clock
        "clock_offset_s": offset_s,
        "mission_end_app_s": end_app_s,
    }
    trace = {
        "observer": {"t_s": [], "tau_nm": [], "armed": []},
        "threshold_nm": cfg.detector.threshold_nm,
        "detector_axes": list(cfg.detector.axes),
        "path": truth["path"],
        "true_roof": {k: truth["roof"][k] for k in ("present", "normal_ned", "point_ned_m")},
        "estimated_plane": None if result.plane is None else asdict(result.plane),
        "plan": None if result.plan is None else asdict(result.plan),
    }
    if flown.mission is not None:
        tr = flown.mission.observer_trace()
        trace["observer"] = {"t_s": [t - offset_s for t in tr.t_s], "tau_nm": tr.tau_nm, "armed": tr.armed}
    return SimReport(summary, result, trace)


def _true_roof(roof: dict[str, Any] | None) -> TrueRoof | None:
    """The world's roof as the log's scene draws it (None: a world without a roof, or an older one)."""
    if not roof or not roof.get("present"):
        return None
    p, n = roof["point_ned_m"], roof["normal_ned"]
    return TrueRoof(point_ned_m=(p[0], p[1], p[2]), normal_ned=(n[0], n[1], n[2]))


async def _run(
    sc_path: Path,
    vehicle_path: Path,
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    live: PhaseHook | None,
    max_wall_s: float,
    port: int | None,
    options: RunOptions,
    companion: Sequence[CompanionFault] = (),
    watch: Watch | None = None,
) -> tuple[_Flown, dict[str, Any]]:
    port = port or free_udp_port()
    bridge = await BridgeProcess.start(port, scenario=sc_path, vehicle=vehicle_path)
    try:
        if not companion and watch is None:
            app = wire_app_config(port, bridge.pty, options)
            flown = await _fly_wire(app, vehicle, cfg, live, max_wall_s, options, _true_roof(bridge.roof))
        else:
            flown = await _fly_with_faults(
                bridge, port, vehicle, cfg, live, max_wall_s, options, companion, watch
            )
        truth = await bridge.stop()
    finally:
        await bridge.kill()
    return flown, truth


def _flood_telemetry(options: RunOptions, tmp: Path) -> tuple[RunOptions, tuple[str, str]]:
    """The run's telemetry on a loopback endpoint (one ground station known) for a command flood to hit."""
    stations = tmp / "ground_stations.txt"
    stations.write_text("gs-lab:" + "t" * 32 + "\n")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    telemetry = TelemetryConfig(enabled=True, listen=(endpoint,), ground_stations_file=str(stations))
    return replace(options, telemetry=telemetry), (endpoint, f"uam/{options.vehicle_id}")


async def _fly_with_faults(
    bridge: BridgeProcess,
    port: int,
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    live: PhaseHook | None,
    max_wall_s: float,
    options: RunOptions,
    companion: Sequence[CompanionFault],
    watch: Watch | None = None,
) -> _Flown:
    """The flight with its companion faults: the app's servo port a symlink to the world's pty (so the
    adapter can come back as a new tty), the injector a task beside the flight, cancelled at its end."""
    with tempfile.TemporaryDirectory(prefix="uamflight-dev-") as dev:
        link = Path(dev) / "ttyUSB-servos"
        point_link(link, bridge.pty)
        if options.mcap_path is not None and any(
            isinstance(f, LogFull) and f.when == "before" for f in companion
        ):
            options.mcap_path.parent.mkdir(parents=True, exist_ok=True)
            options.mcap_path.unlink(missing_ok=True)
            options.mcap_path.symlink_to("/dev/full")  # the partition is full before the first byte
        zenoh = None
        if any(isinstance(f, CommandFlood) for f in companion):
            options, zenoh = _flood_telemetry(options, Path(dev))
        injector = Injector(list(companion), World(bridge.request, link, zenoh))
        await injector.before_flight()
        app = wire_app_config(port, str(link), options)
        async with asyncio.TaskGroup() as tg:
            faults = tg.create_task(injector.run(), name="companion-faults")
            if watch is not None:
                watching = tg.create_task(watch.run(), name="resource-watch")
            try:
                flown = await _fly_wire(
                    app, vehicle, cfg, live, max_wall_s, options, _true_roof(bridge.roof), injector.on_phase
                )
            finally:
                faults.cancel()
                if watch is not None:
                    watching.cancel()
        flown.injected = tuple(injector.done)
        return flown
