"""Composition root of a SITL run: the PyBullet backend, the mission, ground truth, the report.

`uamflight sim` and the campaign runner call `run_sim`; its `summary` is the documented `--json` object.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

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
from uamflight.runtime import PortsHook, fly, open_outputs
from uamflight.service import Lifecycle
from uamflight.telemetry.foxglove_live import FoxgloveLive
from uamflight.telemetry.log import FlightLog, LogStats
from uamflight.telemetry.scene import TrueRoof
from uamflight_sim.inprocess.backend import SimBackend
from uamflight_sim.inprocess.episodes import ContactEpisodes
from uamflight_sim.inprocess.sitl import mission_for, override_mission
from uamflight_sim.scenario import Scenario, load_scenario

logger = logging.getLogger(__name__)

__all__ = [
    "ContactEpisodes",
    "RunOptions",
    "SimReport",
    "build_scenario",
    "mission_for",
    "run_sim",
    "summarize",
    "write_run_dir",
]

TRUTH_PERIOD_S = 0.005  # ground-truth contact sampling for detection latencies
PATH_DECIMATION = 4  # the true path is kept at 50 Hz


@dataclass
class SimReport:
    summary: dict[str, Any]
    result: MissionResult
    trace: dict[str, Any]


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
class TruePath:
    """Decimated true vehicle path for the figures."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass(frozen=True)
class RunOptions:
    """What a SITL run opens beside the mission: Zenoh telemetry and an MCAP flight log (never needed to
    fly), and whether it runs as a service."""

    telemetry: TelemetryConfig | None = None
    vehicle_id: str = "sim"
    mcap_path: Path | None = None
    # As a service (the CLI, not the campaign's workers): SIGTERM/SIGINT land or stop, sd_notify.
    service: bool = False
    ports_hook: PortsHook | None = None  # wraps the mission's ports (the CLI's hidden debug stall)
    # A live Foxglove WebSocket view of the run on (host, port); port 0 picks a free one.
    foxglove: tuple[str, int] | None = None


async def _fly(
    backend: SimBackend,
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    live: PhaseHook | None,
    max_wall_s: float,
    options: RunOptions = RunOptions(),
) -> tuple[Mission, ContactEpisodes, TruePath, str | None, LogStats | None]:
    life = Lifecycle() if options.service else None
    m_flight: Flight = backend.flight
    m_clock: Clock = backend.clock
    if life is not None and options.ports_hook is not None:
        m_flight, m_clock = options.ports_hook(m_flight, m_clock, life)
    hook = live if life is None else life.phase_hook(live)
    mission = Mission(m_flight, backend.arms, m_clock, vehicle, cfg, on_phase=hook)
    episodes = ContactEpisodes()
    path = TruePath()
    error: str | None = None
    logs: list[FlightLog] = []  # the run's flight log, for its figures after the stop

    async def watch_truth() -> None:
        clock = backend.clock
        n = 0
        try:
            while True:
                gt = backend.truth()
                on_roof = [c for c in gt.contacts if c.other == "roof"]
                force = {"right": 0.0, "left": 0.0}
                for c in on_roof:
                    force["right" if c.link.startswith("right") else "left"] += c.normal_force_n
                episodes.update(gt.t_s, {c.link for c in on_roof}, force)
                if n % PATH_DECIMATION == 0:
                    path.t_s.append(gt.t_s)
                    path.pos_ned_m.append(gt.pos_ned_m)
                n += 1
                await clock.sleep(TRUTH_PERIOD_S)
        except SimEnded:
            return  # the world stopped after the mission: nothing more to watch

    try:
        # A wall-clock backstop only: every phase has its own timeout on sim time.
        async with contextlib.AsyncExitStack() as stack:
            if life is not None:
                life.install_signals()
                stack.callback(life.remove_signals)
            view = None
            true_roof = _true_roof(backend)
            if options.foxglove is not None:
                host, port = options.foxglove
                view = FoxgloveLive(vehicle, host=host, port=port, true_roof=true_roof)
                await asyncio.to_thread(view.start)  # raises FoxgloveUnavailable: the caller says why
                stack.callback(view.stop)
                logger.warning("foxglove: live view on ws://%s:%d", host, view.port)
            outputs = await open_outputs(
                mission,
                stack,
                vehicle_id=options.vehicle_id,
                telemetry=options.telemetry,
                log_path=options.mcap_path,
                # Faster than real time the raw inputs arrive ~10x faster than on the drone: a deep queue
                # (and a long final drain) keeps every sample instead of dropping the oldest.
                log_queue_depth=2_000_000,
                log_drain_s=120.0,
                log_metadata={"vehicle": vehicle.name},
                true_roof=true_roof,
                live=view,
            )
            if outputs.log is not None:
                logs.append(outputs.log)
            async with asyncio.timeout(max_wall_s):
                await fly(
                    mission,
                    {"sim.physics": backend.run(), "sim.truth": watch_truth()},
                    outputs=outputs,
                    lifecycle=life,
                    guard_helpers=False,  # the world itself: if it fails, the run has failed
                    on_mission_end=backend.stop,
                )
    except* SimEnded:
        error = Reason.SIM_TIME_EXCEEDED
    except* TimeoutError:
        error = Reason.WALL_TIME_EXCEEDED
    return mission, episodes, path, error, (logs[0].stats if logs else None)


def _true_roof(backend: SimBackend) -> TrueRoof | None:
    roof = backend.truth().roof
    if not roof.present:
        return None
    return TrueRoof(point_ned_m=roof.point_ned_m, normal_ned=roof.normal_ned)


def run_sim(
    *,
    scenario: str | Path | Scenario | None = None,
    slope_deg: float | None = None,
    roof_heading_deg: float | None = None,
    seed: int | None = None,
    mode_3d: str | None = None,
    gui: bool = False,
    speed: float | None = None,
    vehicle_path: str | Path = CONFIG_DIR / "vehicle.yaml",
    mission_path: str | Path = CONFIG_DIR / "mission.yaml",
    max_wall_s: float = 600.0,
    live: PhaseHook | None = None,
    options: RunOptions = RunOptions(),
    mission_overrides: Mapping[str, Any] | None = None,
) -> SimReport:
    vehicle = load_vehicle(vehicle_path)
    sc = build_scenario(scenario, slope_deg, roof_heading_deg, seed)
    cfg = mission_for(sc, override_mission(load_mission(mission_path), mission_overrides or {}), mode_3d)
    t0 = wall_time_s()
    backend = SimBackend(vehicle, sc, seed=sc.seed, gui=gui, speed=speed)
    try:
        mission, episodes, path, error, log_stats = asyncio.run(
            _fly(backend, vehicle, cfg, live, max_wall_s, options)
        )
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
    if log_stats is not None:
        summary["flight_log"] = log_stats.summary()
    tr = mission.observer_trace()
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
                "confirmation_latency_s": episodes.latency(c.arm, c.confirmed_t_s)
                if c.confirmed_t_s is not None and lat is not None
                else None,
                "force_at_detection_n": episodes.force_at(c.arm, c.t_s) if lat is not None else None,
                "force_at_confirmation_n": episodes.force_at(c.arm, c.confirmed_t_s)
                if lat is not None
                else None,
                "force_estimate_n": c.force_n,
                "angle_deg": c.angle_deg,
                "method": c.method,
                "tau_nm": list(c.tau_nm),
                "confirmed_t_s": c.confirmed_t_s,
                "confirmed_by": c.confirmed_by,
                "outlier_distance_m": c.outlier_distance_m,
            }
        )
    roll, pitch, _ = matrix_to_euler(quat_to_matrix(gt.q_wxyz))
    on_roof = result.outcome == "landed"
    takeoff = next((p.start_s for p in result.phases if p.name == "takeoff"), None)
    ends = [p.end_s if p.end_s is not None else p.start_s for p in result.phases]
    flight_time = None if takeoff is None or not ends else max(ends) - takeoff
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
        "incline_ci95_deg": None if plane is None else plane.incline_ci95_deg,
        "true_roof_heading_deg": true_heading,
        "estimated_roof_heading_deg": est_heading,
        "heading_error_deg": herr,
        "heading_ci95_deg": None if plane is None else plane.heading_ci95_deg,
        "plane_points": None if plane is None else plane.n_points,
        "mode_3d": result.mode_3d,
        "contacts": contacts,
        "false_contacts": false_contacts,
        "rejected_contacts": [{"t_s": r.t_s, "why": r.why} for r in result.rejected],
        "pipeline": dict(result.pipeline),
        "phases": [
            {"name": p.name, "start_s": p.start_s, "end_s": p.end_s, **({"note": p.note} if p.note else {})}
            for p in result.phases
        ],
        "bias_nm": list(result.bias_nm),
        "final_pos_ned_m": list(gt.pos_ned_m),
        "final_tilt_deg": math.degrees(math.hypot(roll, pitch)),
        "disarmed": result.disarmed,
        "sim_time_s": gt.t_s,
        "flight_time_s": flight_time,
        "wall_time_s": wall_s,
    }


def write_run_dir(out: Path, report: SimReport) -> None:
    """summary.json (the --json object) and trace.json (residual, phases, path, planes) for the figures."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(report.summary, indent=2))
    (out / "trace.json").write_text(json.dumps(report.trace, default=list))
