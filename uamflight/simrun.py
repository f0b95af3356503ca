"""Composition root of a SITL run: the PyBullet backend, the mission, ground truth, the report.

`uamflight sim` and the campaign runner call `run_sim`; its `summary` is the documented `--json` object.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from sim.scenario import Scenario, load_scenario
from uamflight.app import Lifecycle
from uamflight.backends.sim import SimBackend
from uamflight.clock import SimEnded, wall_time_s
from uamflight.config import (
    CONFIG_DIR,
    MissionConfig,
    TelemetryConfig,
    VehicleConfig,
    load_mission,
    load_vehicle,
)
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission, PhaseHook
from uamflight.model.frames import matrix_to_euler, quat_to_matrix, wrap_pi
from uamflight.ports import Clock, Flight
from uamflight.reasons import Reason
from uamflight.taps import MissionTap

TRUTH_PERIOD_S = 0.005  # ground-truth contact sampling for detection latencies
PATH_DECIMATION = 4  # the true path is kept at 50 Hz
# A registered contact counts as true when its arm touched the roof at most this long before.
LATENCY_WINDOW_S = 10.0
# Default probing start above the roof's top-surface centre: high enough that the arms' probing pose
# clears a 45 deg roof on the uphill side (0.52 m at the end-effector); the search pattern comes down.
PROBE_HEIGHT_ABOVE_ROOF_M = 0.8


@dataclass
class ContactEpisodes:
    """Ground-truth onsets of each arm's contact with the roof."""

    onsets: dict[str, list[float]] = field(default_factory=lambda: {"right": [], "left": []})
    touching: dict[str, bool] = field(default_factory=lambda: {"right": False, "left": False})

    def update(self, t_s: float, links: set[str]) -> None:
        for side in ("right", "left"):
            now = any(name.startswith(side) for name in links)
            if now and not self.touching[side]:
                self.onsets[side].append(t_s)
            self.touching[side] = now

    def latency(self, side: str, t_s: float) -> float | None:
        before = [t for t in self.onsets.get(side, []) if t <= t_s + 1e-9]
        if not before or t_s - before[-1] > LATENCY_WINDOW_S:
            return None
        return t_s - before[-1]


@dataclass
class SimReport:
    summary: dict[str, Any]
    result: MissionResult
    trace: dict[str, Any]


def mission_for(scenario: Scenario, cfg: MissionConfig, mode_3d: str | None) -> MissionConfig:
    """The mission config with the scenario's probing start (above the roof) and an optional 3-D mode."""
    if scenario.probe_start_ned_m is not None:
        start = scenario.probe_start_ned_m
    else:
        cx, cy, cz = scenario.roof.center_ned_m
        start = (cx, cy, cz - PROBE_HEIGHT_ABOVE_ROOF_M)
    approach = cfg.approach.model_copy(update={"probe_start_ned_m": start, "yaw_deg": scenario.start.yaw_deg})
    update: dict[str, Any] = {"approach": approach}
    if mode_3d is not None:
        update["mode_3d"] = cfg.mode_3d.model_copy(update={"enabled": mode_3d})
    return MissionConfig.model_validate(
        {**cfg.model_dump(), **{k: v.model_dump() for k, v in update.items()}}
    )


def build_scenario(
    scenario: str | Path | Scenario | None,
    slope_deg: float | None,
    roof_heading_deg: float | None,
    seed: int | None,
) -> Scenario:
    if isinstance(scenario, Scenario):
        sc = scenario  # in memory (the campaign runner): already validated, no file to read
    elif scenario is not None:
        sc = load_scenario(scenario)
    else:
        sc = Scenario()
        roof = sc.roof.model_copy(
            update={
                k: v
                for k, v in (("incline_deg", slope_deg), ("heading_deg", roof_heading_deg))
                if v is not None
            }
        )
        name = f"slope-{roof.incline_deg:g}" + (
            "" if roof_heading_deg is None else f"-heading-{roof_heading_deg:g}"
        )
        sc = Scenario.model_validate({**sc.model_dump(), "name": name, "roof": roof.model_dump()})
    if seed is not None:
        sc = sc.model_copy(update={"seed": seed})
    return sc


@dataclass
class Path3:
    """Decimated true vehicle path for the figures."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass(frozen=True)
class Outputs:
    """Optional outputs of a run: Zenoh telemetry and an MCAP flight log (never needed to fly)."""

    telemetry: TelemetryConfig | None = None
    vehicle_id: str = "sim"
    mcap_path: Path | None = None
    # As a service (the CLI, not the campaign's workers): SIGTERM/SIGINT land or stop, sd_notify.
    service: bool = False
    debug_stall: tuple[float, float] | None = None  # (mission time, wall s): a stuck-loop test hook


async def _fly(
    backend: SimBackend,
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    live: PhaseHook | None,
    max_wall_s: float,
    outputs: Outputs = Outputs(),
) -> tuple[Mission, ContactEpisodes, Path3, str | None]:
    life = Lifecycle() if outputs.service else None
    m_flight: Flight = backend.flight
    m_clock: Clock = backend.clock
    if life is not None and outputs.debug_stall is not None:
        m_flight, m_clock = life.debug_stall(m_flight, m_clock, *outputs.debug_stall)
    hook = live if life is None else life.phase_hook(live)
    mission = Mission(m_flight, backend.arms, m_clock, vehicle, cfg, on_phase=hook)
    episodes = ContactEpisodes()
    path = Path3()
    error: str | None = None
    stack = contextlib.ExitStack()
    publisher = log = None
    if outputs.telemetry is not None:
        from uamflight.telemetry.zenoh import TelemetryPublisher

        publisher = TelemetryPublisher(outputs.vehicle_id, outputs.telemetry, loop=asyncio.get_running_loop())
        publisher.start()
        stack.callback(publisher.stop)
    if outputs.mcap_path is not None:
        from uamflight.telemetry.log import FlightLog

        # Faster than real time the raw inputs arrive ~10x faster than on the drone: a deep queue (and
        # a long final drain) keeps every sample instead of dropping the oldest.
        log = FlightLog(outputs.mcap_path, queue_depth=2_000_000, metadata={"vehicle": vehicle.name})
        log.start()
        stack.callback(log.stop, 120.0)
    tap = MissionTap(mission, publisher, log) if publisher is not None or log is not None else None

    async def watch_truth() -> None:
        clock = backend.clock
        n = 0
        try:
            while True:
                gt = backend.truth()
                episodes.update(gt.t_s, {c.link for c in gt.contacts if c.other == "roof"})
                if n % PATH_DECIMATION == 0:
                    path.t_s.append(gt.t_s)
                    path.pos_ned_m.append(gt.pos_ned_m)
                n += 1
                await clock.sleep(TRUTH_PERIOD_S)
        except SimEnded:
            return  # the world stopped after the mission: nothing more to watch

    async def fly() -> None:
        try:
            await (mission.run() if life is None else life.fly(mission))
        finally:
            backend.stop()

    async def run_tap() -> None:
        if tap is None:
            return
        try:
            await tap.run()
        except SimEnded:
            return

    try:
        # A wall-clock backstop only: every phase has its own timeout on sim time.
        with stack:
            if life is not None:
                life.install_signals()
                stack.callback(life.remove_signals)
            async with asyncio.timeout(max_wall_s), asyncio.TaskGroup() as tg:
                tg.create_task(backend.run(), name="sim.physics")
                watcher = tg.create_task(watch_truth(), name="sim.truth")
                tapper = tg.create_task(run_tap(), name="telemetry.tap")
                dog = tg.create_task(life.watchdog(mission), name="sd.watchdog") if life else None
                flight = tg.create_task(fly(), name="mission")
                await asyncio.wait({flight})
                if tap is not None:
                    tap.sample()  # the final phase and outcome go out too
                watcher.cancel()
                tapper.cancel()
                if dog is not None:
                    dog.cancel()
                if life is not None:
                    life.notify.stopping(f"mission {mission.result.outcome} {mission.result.reason}".strip())
    except* SimEnded:
        error = Reason.SIM_TIME_EXCEEDED
    except* TimeoutError:
        error = Reason.WALL_TIME_EXCEEDED
    return mission, episodes, path, error


def run_sim(
    *,
    scenario: str | Path | Scenario | None = None,
    slope_deg: float | None = None,
    roof_heading_deg: float | None = None,
    seed: int | None = None,
    mode_3d: str | None = None,
    gui: bool = False,
    vehicle_path: str | Path = CONFIG_DIR / "vehicle.yaml",
    mission_path: str | Path = CONFIG_DIR / "mission.yaml",
    max_wall_s: float = 600.0,
    live: PhaseHook | None = None,
    outputs: Outputs = Outputs(),
) -> SimReport:
    vehicle = load_vehicle(vehicle_path)
    sc = build_scenario(scenario, slope_deg, roof_heading_deg, seed)
    cfg = mission_for(sc, load_mission(mission_path), mode_3d)
    t0 = wall_time_s()
    backend = SimBackend(vehicle, sc, seed=sc.seed, gui=gui)
    try:
        mission, episodes, path, error = asyncio.run(_fly(backend, vehicle, cfg, live, max_wall_s, outputs))
        result = mission.result
        gt = backend.truth()
    finally:
        backend.close()
    wall = wall_time_s() - t0
    if error is not None and result.outcome == "landed":
        result.outcome = "failed"
    if error is not None:
        result.outcome, result.reason = "failed", error
    summary = summarize(sc, result, episodes, gt, wall)
    tr = mission.ctx.pipeline.trace
    trace = {
        "observer": {"t_s": tr.t_s, "tau_nm": tr.tau_nm, "armed": tr.armed},
        "threshold_nm": cfg.detector.threshold_nm,
        "detector_axes": list(cfg.detector.axes),
        "path": {"t_s": path.t_s, "pos_ned_m": path.pos_ned_m},
        "true_roof": {
            "present": gt.roof.present,
            "normal_ned": list(gt.roof.normal_ned),
            "point_ned_m": list(gt.roof.point_ned_m),
        },
        "estimated_plane": None if result.plane is None else asdict(result.plane),
        "plan": None if result.plan is None else asdict(result.plan),
    }
    return SimReport(summary, result, trace)


def _heading_deg(v: float) -> float:
    return v % 360.0


def summarize(
    sc: Scenario, result: MissionResult, episodes: ContactEpisodes, gt: Any, wall_s: float
) -> dict[str, Any]:
    roof = gt.roof
    plane = result.plane
    true_incline = roof.incline_deg if roof.present else None
    true_heading = _heading_deg(roof.heading_deg) if roof.present and roof.incline_deg > 0 else None
    est_incline = plane.incline_deg if plane is not None else None
    est_heading = plane.downhill_heading_deg if plane is not None else None
    err = None if true_incline is None or est_incline is None else true_incline - est_incline
    herr = None
    if true_heading is not None and est_heading is not None:
        herr = math.degrees(wrap_pi(math.radians(est_heading - true_heading)))
    contacts = []
    false_contacts = 0
    for c in result.contacts:
        lat = episodes.latency(c.arm, c.t_s)
        false_contacts += lat is None
        contacts.append(
            {
                "arm": c.arm,
                "t_s": c.t_s,
                "point_world_m": list(c.point_world_m),
                "detection_latency_s": lat,
                "angle_deg": c.angle_deg,
                "method": c.method,
                "tau_nm": list(c.tau_nm),
                "confirmed_t_s": c.confirmed_t_s,
                "confirmed_by": c.confirmed_by,
            }
        )
    roll, pitch, _ = matrix_to_euler(quat_to_matrix(gt.q_wxyz))
    on_roof = result.outcome == "landed"
    return {
        "schema_version": 1,
        "scenario": sc.name,
        "seed": sc.seed,
        "landed": bool(on_roof and result.touched_down),
        "outcome": result.outcome,
        "reason": result.reason,
        "message": result.message,
        "true_incline_deg": true_incline,
        "estimated_incline_deg": est_incline,
        "incline_error_deg": err,
        "true_roof_heading_deg": true_heading,
        "estimated_roof_heading_deg": est_heading,
        "heading_error_deg": herr,
        "mode_3d": result.mode_3d,
        "contacts": contacts,
        "false_contacts": false_contacts,
        "rejected_contacts": [{"t_s": r.t_s, "why": r.why} for r in result.rejected],
        "pipeline": dict(result.pipeline),
        "phases": [{"name": p.name, "start_s": p.start_s, "end_s": p.end_s} for p in result.phases],
        "bias_nm": list(result.bias_nm),
        "final_pos_ned_m": list(gt.pos_ned_m),
        "final_tilt_deg": math.degrees(math.hypot(roll, pitch)),
        "disarmed": result.disarmed,
        "sim_time_s": gt.t_s,
        "wall_time_s": wall_s,
    }


def write_run_dir(out: Path, report: SimReport) -> None:
    """summary.json (the --json object) and trace.json (residual, phases, path, planes) for the figures."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(report.summary, indent=2))
    (out / "trace.json").write_text(json.dumps(report.trace, default=list))
