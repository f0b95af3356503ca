"""`uamflight sim`: fly the whole mission in the PyBullet world, faster than real time, and report.

Exit 0 landed on the roof (or stopped by SIGTERM/SIGINT and safely down), 1 aborted or failed (the reason
is printed), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from uamflight.config import CONFIG_DIR
from uamflight.telemetry.foxglove_live import add_foxglove_options

SUMMARY_SCHEMA_VERSION = 1


def add_parser(sub: Any) -> None:
    p = sub.add_parser("sim", help="fly the mission in the SITL world (headless, faster than real time)")
    p.add_argument(
        "--scenario", metavar="FILE", help="scenario YAML, or a name in sim/scenarios/ (e.g. paper-20.6)"
    )
    p.add_argument("--slope", type=float, metavar="DEG", help="roof incline [deg] (default scenario's roof)")
    p.add_argument("--roof-heading", type=float, metavar="DEG", help="roof downhill heading from north [deg]")
    p.add_argument("--seed", type=int, metavar="N", help="noise seed (same seed, same run)")
    p.add_argument(
        "--mode-3d", choices=("auto", "on", "off"), help="gather a third contact (default: config)"
    )
    p.add_argument("--gui", action="store_true", help="show the PyBullet window")
    p.add_argument(
        "--speed",
        type=float,
        metavar="X",
        help="at most X sim seconds per wall second (1: live, to watch in the monitor or the window); "
        "default: as fast as the machine goes",
    )
    p.add_argument("--log", type=Path, metavar="DIR", help="write the run (summary and traces) into DIR")
    p.add_argument("--json", action="store_true", help="print one JSON object (schema in the README)")
    p.add_argument("--telemetry", action="store_true", help="publish telemetry over Zenoh while flying")
    p.add_argument(
        "--zenoh-listen", metavar="ENDPOINT", default="tcp/127.0.0.1:7447", help="Zenoh listen endpoint"
    )
    add_foxglove_options(
        p, "the run live, its streams and 3-D scene (paced to real time unless --speed says otherwise)"
    )
    p.add_argument("--vehicle-id", default="sim", help="the vehicle's key chunk: topics under uam/<id>/")
    p.add_argument("--ground-stations", type=Path, metavar="FILE", help="'id:token' lines allowed to command")
    p.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml", help="vehicle config")
    p.add_argument("--mission", type=Path, default=CONFIG_DIR / "mission.yaml", help="mission config")
    p.add_argument(
        "--wire",
        action="store_true",
        help="wire-level SITL in real time: the world serves MAVLink on UDP and the servo bus on a pty, "
        "the app flies it with the mavsdk + feetech backends (the drone's code path)",
    )
    p.add_argument("--port", type=int, metavar="N", help="--wire: the MAVLink UDP port (default: a free one)")
    p.add_argument("--max-wall-s", type=float, default=600.0, help="give up after this much wall time [s]")
    # Test hook (hidden): from mission time S on, the mission's awaits hang for W wall seconds.
    p.add_argument("--debug-stall-at", type=float, metavar="S", help=argparse.SUPPRESS)
    p.add_argument("--debug-stall-for", type=float, metavar="W", default=5.0, help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def _usage_error(msg: str) -> int:
    print(f"uamflight sim: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    limits = (
        ("slope", 0.0, 60.0),
        ("roof_heading", -360.0, 360.0),
        ("max_wall_s", 1.0, 86400.0),
        ("speed", 0.05, 1000.0),
    )
    for name, lo, hi in limits:
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and lo <= v <= hi):
            return _usage_error(f"--{name.replace('_', '-')} must be within {lo:g}..{hi:g}")
    if args.seed is not None and not 0 <= args.seed < 2**32:
        return _usage_error("--seed must be within 0..4294967295")
    if args.scenario is not None and (args.slope is not None or args.roof_heading is not None):
        return _usage_error("give either --scenario or --slope/--roof-heading, not both")
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        return _usage_error("--foxglove must be within 0..65535 (a TCP port)")
    if args.wire:
        return _run_wire(args)
    if args.port is not None:
        return _usage_error("--port needs --wire")
    from uamflight.telemetry.foxglove_live import FoxgloveUnavailable
    from uamflight_sim.inprocess.run import run_sim

    speed = args.speed if args.speed is not None or args.foxglove is None else 1.0  # a live view: live
    try:
        report = run_sim(**_run_kwargs(args), gui=args.gui, speed=speed)
    except FoxgloveUnavailable as exc:  # opened before the flight: nothing has flown yet
        return _usage_error(str(exc))
    return _finish(args, report)


def _options(args: argparse.Namespace) -> Any:
    """Telemetry, the flight log (`--log DIR`: DIR/flight.mcap) and the service: the same with --wire."""
    from uamflight.config import TelemetryConfig
    from uamflight_sim.inprocess.run import RunOptions

    tel = None
    if args.telemetry:
        # Faster than real time the streams arrive ~15x faster per wall second than on the drone, while
        # the publisher's worker thread competes with the physics for the GIL: a deep hand-off keeps the
        # samples (they go out a little later) instead of dropping the oldest.
        tel = TelemetryConfig(
            enabled=True,
            queue_depth=65536,
            listen=(args.zenoh_listen,),
            ground_stations_file=None if args.ground_stations is None else str(args.ground_stations),
        )
    mcap = None if args.log is None else args.log / "flight.mcap"
    hook = None
    if args.debug_stall_at is not None:
        from uamflight.debug.stall import stall_hook

        hook = stall_hook(args.debug_stall_at, args.debug_stall_for)
    fox = None if args.foxglove is None else (args.foxglove_host, args.foxglove)
    return RunOptions(
        telemetry=tel,
        vehicle_id=args.vehicle_id,
        mcap_path=mcap,
        service=True,
        ports_hook=hook,
        foxglove=fox,
    )


def _run_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """What an in-process and a wire run take alike from the command line."""
    return {
        "scenario": args.scenario,
        "slope_deg": args.slope,
        "roof_heading_deg": args.roof_heading,
        "seed": args.seed,
        "mode_3d": args.mode_3d,
        "vehicle_path": args.vehicle,
        "mission_path": args.mission,
        "max_wall_s": args.max_wall_s,
        "live": None if args.json else _print_phase,
        "options": _options(args),
    }


def _run_wire(args: argparse.Namespace) -> int:
    if args.gui:
        return _usage_error("--gui is not available with --wire")
    if args.speed is not None:
        return _usage_error("--speed is not available with --wire (it flies in real time)")
    if args.foxglove is not None:
        return _usage_error("--foxglove is not available with --wire yet: watch its telemetry instead")
    if args.port is not None and not 1024 <= args.port <= 65535:
        return _usage_error("--port must be within 1024..65535")
    from uamflight_sim.wire.run import run_wire

    report = run_wire(**_run_kwargs(args), port=args.port)
    return _finish(args, report)


def _finish(args: argparse.Namespace, report: Any) -> int:
    """Write the run directory, print the summary, and give the exit code (the same for --wire)."""
    if args.log is not None:
        from uamflight_sim.inprocess.run import write_run_dir

        write_run_dir(args.log, report)
    if args.json:
        print(json.dumps(report.summary))
    else:
        print(human_summary(report.summary))
    if report.summary["reason"] == "shutdown_signal":  # stopped by SIGTERM/SIGINT: 0 once safely down
        return 0 if report.summary["disarmed"] else 1
    return 0 if report.summary["landed"] else 1


def _print_phase(name: str, t_s: float) -> None:
    print(f"[{t_s:7.2f} s] {name}", flush=True)


def _fmt(v: float | None, unit: str = " deg") -> str:
    return "n/a" if v is None else f"{v:.2f}{unit}"


def human_summary(s: dict[str, Any]) -> str:
    lines = [f"scenario {s['scenario']} (seed {s['seed']})"]
    lines.append("phases:")
    for ph in s["phases"]:
        end = "   ...  " if ph["end_s"] is None else f"{ph['end_s']:7.2f}"
        lines.append(f"  {ph['name']:<10} {ph['start_s']:7.2f} -> {end} s")
    lines.append(f"contacts ({len(s['contacts'])}):")
    for c in s["contacts"]:
        p = ", ".join(f"{v:+.3f}" for v in c["point_world_m"])
        lat = _fmt(c["detection_latency_s"], " s")
        lines.append(f"  {c['arm']:<5} t {c['t_s']:7.2f} s  at ({p}) m NED  detection latency {lat}")
    for r in s.get("rejected_contacts", []):
        lines.append(f"  rejected at {r['t_s']:.2f} s: {r['why']}")
    dropped = s.get("pipeline", {}).get("gyro_dropped", 0)
    if dropped:
        lines.append(f"gyro samples dropped by the spike filter: {dropped}")
    inc_ci, head_ci = s.get("incline_ci95_deg"), s.get("heading_ci95_deg")
    lines.append(
        f"incline: true {_fmt(s['true_incline_deg'])}, estimated {_fmt(s['estimated_incline_deg'])}"
        f"{'' if inc_ci is None else f' +- {inc_ci:.2f} (95 %)'}, error {_fmt(s['incline_error_deg'])}"
    )
    lines.append(
        f"roof heading: true {_fmt(s['true_roof_heading_deg'])}, "
        f"estimated {_fmt(s['estimated_roof_heading_deg'])}"
        f"{'' if head_ci is None else f' +- {head_ci:.1f} (95 %)'} "
        f"({'3-D fit' if s['mode_3d'] else 'heading-aligned 2-point fit'})"
    )
    if s["landed"]:
        lines.append(f"LANDED on the roof, body tilt {_fmt(s['final_tilt_deg'])}")
    else:
        lines.append(f"NOT LANDED on the roof: {s['outcome']}: {s['reason']} ({s['message']})")
    ratio = s["sim_time_s"] / s["wall_time_s"] if s["wall_time_s"] > 0 else float("inf")
    lines.append(
        f"sim time {s['sim_time_s']:.1f} s, wall time {s['wall_time_s']:.1f} s ({ratio:.1f}x real time)"
    )
    return "\n".join(lines)
