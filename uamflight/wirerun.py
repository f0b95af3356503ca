"""Composition root of a wire-level SITL run (`uamflight sim --wire`): the drone's code path on a simulator.

The world (sim.mavlink_bridge) runs in real time in a child process: a PX4-like autopilot on MAVLink/UDP
and six servos on a pty. This process runs what the drone runs: `MavsdkFlight` (real MAVSDK), the
Feetech driver on the pty (real pyserial), the mission, all on the RealClock. At the end the child
hands over its ground truth, and the report is `uamflight.simrun.summarize`'s, so `--json` is the same.

Times in the report are on the autopilot's clock (sim time), like `uamflight sim`: the app's RealClock
times are shifted by the offset the backend measured between the two clocks (`AutopilotTime`).
"""

from __future__ import annotations

import asyncio
import tempfile
from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import yaml

from sim.bridge_client import BridgeProcess, free_udp_port
from uamflight.backends.feetech.arms import FeetechArms
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.mavsdk import MavsdkFlight
from uamflight.clock import RealClock, wall_time_s
from uamflight.config import CONFIG_DIR, load_mission, load_vehicle
from uamflight.config.app import FeetechArmsBackend, MavsdkFlightBackend
from uamflight.errors import UamError
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.reasons import Reason
from uamflight.simrun import ContactEpisodes, SimReport, build_scenario, mission_for, summarize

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


async def _fly_wire(
    bridge: BridgeProcess,
    port: int,
    vehicle_path: Path,
    mission_cfg: Any,
    live: PhaseHook | None,
    max_wall_s: float,
) -> tuple[Mission, MavsdkFlight, float, str | None]:
    vehicle = load_vehicle(vehicle_path)
    clock = RealClock()
    t_start = clock.now()  # the bridge's sim time is ~0 now: the offset until a sample tells better
    flight_cfg = MavsdkFlightBackend(url=f"udpin://127.0.0.1:{port}")
    arms_cfg = FeetechArmsBackend(port=bridge.pty)
    bus = FeetechBus(arms_cfg.port, arms_cfg.baud, arms_cfg.retries, margin_s=WIRE_BUS_MARGIN_S)
    error: str | None = None
    flight = MavsdkFlight(flight_cfg, vehicle, clock)

    def offset() -> float:
        return flight.time_map.offset_s if flight.time_map.offset_s is not None else t_start

    def on_phase(name: str, t_s: float) -> None:
        if live is not None:
            live(name, t_s - offset())

    arms = FeetechArms(vehicle, arms_cfg, clock, bus=bus)
    mission = Mission(flight, arms, clock, vehicle, mission_cfg, on_phase=on_phase)
    try:
        async with asyncio.timeout(max_wall_s), flight, arms, asyncio.TaskGroup() as tg:
            backends = [
                tg.create_task(flight.run(), name="mavsdk"),
                tg.create_task(arms.run(), name="feetech"),
            ]
            await mission.run()
            for t in backends:
                t.cancel()
    except* TimeoutError:
        error = Reason.WALL_TIME_EXCEEDED
    except* UamError as eg:
        error = type(eg.exceptions[0]).__name__
    return mission, flight, offset(), error


def run_wire(
    *,
    scenario: str | Path | None = None,
    slope_deg: float | None = None,
    roof_heading_deg: float | None = None,
    seed: int | None = None,
    mode_3d: str | None = None,
    vehicle_path: str | Path = CONFIG_DIR / "vehicle.yaml",
    mission_path: str | Path = CONFIG_DIR / "mission.yaml",
    max_wall_s: float = 600.0,
    live: PhaseHook | None = None,
    port: int | None = None,
) -> SimReport:
    sc = build_scenario(scenario, slope_deg, roof_heading_deg, seed)
    cfg = mission_for(sc, load_mission(mission_path), mode_3d)
    t0 = wall_time_s()
    with tempfile.TemporaryDirectory(prefix="uamflight-wire-") as tmp:
        sc_path = Path(tmp) / "scenario.yaml"
        sc_path.write_text(yaml.safe_dump(sc.model_dump(mode="json")))
        mission, flight, offset_s, error, truth = asyncio.run(
            _run(sc_path, Path(vehicle_path), cfg, live, max_wall_s, port)
        )
    wall = wall_time_s() - t0
    result = mission.result
    _shift_result(result, offset_s)
    if error is not None:
        result.outcome, result.reason = "failed", error
    roof = SimpleNamespace(**truth["roof"])
    gt = SimpleNamespace(
        t_s=truth["t_s"], pos_ned_m=tuple(truth["pos_ned_m"]), q_wxyz=tuple(truth["q_wxyz"]), roof=roof
    )
    episodes = ContactEpisodes(onsets={k: list(v) for k, v in truth["onsets"].items()})
    summary = summarize(sc, result, episodes, gt, wall)
    summary["wire"] = {
        "gyro_samples": flight.stats.gyro_samples,
        "motor_samples": flight.stats.motor_samples,
        "setpoints_sent": flight.stats.setpoints_sent,
        "setpoints_stale": flight.stats.setpoints_stale,
        "link_losses": flight.stats.link_losses,
        "bridge_slip_s": truth["status"]["slip_s"],
        "bridge_max_lag_s": truth["status"]["max_lag_s"],
        "arm_force_commands": truth["status"]["arm_force_commands"],
    }
    tr = mission.ctx.pipeline.trace
    trace = {
        "observer": {"t_s": [t - offset_s for t in tr.t_s], "tau_nm": tr.tau_nm, "armed": tr.armed},
        "threshold_nm": cfg.detector.threshold_nm,
        "detector_axes": list(cfg.detector.axes),
        "path": truth["path"],
        "true_roof": {k: truth["roof"][k] for k in ("present", "normal_ned", "point_ned_m")},
        "estimated_plane": None if result.plane is None else asdict(result.plane),
        "plan": None if result.plan is None else asdict(result.plan),
    }
    return SimReport(summary, result, trace)


async def _run(
    sc_path: Path, vehicle_path: Path, cfg: Any, live: PhaseHook | None, max_wall_s: float, port: int | None
) -> tuple[Mission, MavsdkFlight, float, str | None, dict[str, Any]]:
    port = port or free_udp_port()
    bridge = await BridgeProcess.start(port, scenario=sc_path, vehicle=vehicle_path)
    try:
        mission, flight, offset_s, error = await _fly_wire(bridge, port, vehicle_path, cfg, live, max_wall_s)
        truth = await bridge.stop()
    finally:
        await bridge.kill()
    return mission, flight, offset_s, error, truth
