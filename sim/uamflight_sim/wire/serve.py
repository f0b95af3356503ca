"""`uamflight sitl serve`: the wire-level world on its own, in real time, for `uamflight run` to fly.

The world of `uamflight sim --wire` (uamflight_sim.wire.server.MavlinkBridge: a PX4-like autopilot on
MAVLink/UDP and six Feetech servos on a pseudo-terminal) without an app of its own: `uamflight run
--config config/sitl-wire.yaml` in a second terminal is the drone's own composition root against it. The
pty's name changes every start, so it is linked at a fixed path (`--servo-link`, the config's
`arms.port`). It runs until SIGINT or SIGTERM, then writes what it saw (the ground truth, the contacts,
the final pose and whether the vehicle rests on the roof) as JSON to `--summary`.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
from pathlib import Path
from typing import Any, TextIO

from pymavlink.dialects.v20 import common as mav

from uamflight.config import VehicleConfig
from uamflight.errors import ConfigError
from uamflight.model.frames import matrix_to_euler, quat_to_matrix
from uamflight_sim.inprocess.sitl import probe_start_ned_m
from uamflight_sim.scenario import Scenario
from uamflight_sim.wire.server import MavlinkBridge

SUMMARY_SCHEMA_VERSION = 1
REST_SPEED_M_S = 0.05  # slower than this and touching the roof, disarmed: the vehicle rests on it


def check_link_path(link: Path) -> None:
    """ConfigError unless `link` can be (re)made a symlink: a parent directory, nothing but a link there."""
    if not link.parent.is_dir():
        raise ConfigError([f"--servo-link {link}: the directory {link.parent} does not exist"])
    if link.exists() and not link.is_symlink():
        raise ConfigError([f"--servo-link {link}: exists and is not a symbolic link (not replaced)"])


def check_summary_path(path: Path) -> None:
    """ConfigError unless the summary can be written there at the end (found out before, not after)."""
    if not path.parent.is_dir():
        raise ConfigError([f"--summary {path}: the directory {path.parent} does not exist"])
    if path.is_dir() or str(path) == "":
        raise ConfigError([f"--summary {path}: is a directory, not a file"])
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError([f"--summary {path}: not writable"])


def make_link(target: str, link: Path) -> None:
    """`link` -> `target`, replacing an old link atomically (a stale one from a killed world included)."""
    tmp = link.with_name(f".{link.name}.{os.getpid()}")
    tmp.unlink(missing_ok=True)
    os.symlink(target, tmp)
    os.replace(tmp, link)


def world_summary(bridge: MavlinkBridge, stopped_by: str | None) -> dict[str, Any]:
    """What the world saw, from the ground truth (run in the world's thread)."""
    truth = bridge.truth()
    core = bridge.core
    roof = truth["roof"]
    roll, pitch, _ = matrix_to_euler(quat_to_matrix(tuple(truth["q_wxyz"])))
    touching = core.world.contacts()
    on_roof = sorted({c.link for c in touching if c.other == "roof"})
    on_ground = sorted({c.link for c in touching if c.other == "ground"})
    status = truth["status"]
    speed = math.sqrt(sum(v * v for v in truth["vel_ned_m_s"]))
    return {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "scenario": bridge.scenario.name,
        "seed": bridge.scenario.seed,
        "sim_time_s": truth["t_s"],
        "stopped_by": stopped_by,
        "roof": {
            "present": roof["present"],
            "incline_deg": roof["incline_deg"] if roof["present"] else None,
            "heading_deg": roof["heading_deg"] % 360.0 if roof["present"] else None,
            "normal_ned": roof["normal_ned"],
            "point_ned_m": roof["point_ned_m"],
        },
        "contacts": {"onsets_s": truth["onsets"], "first_s": truth["first_contact_s"]},
        "final": {
            "pos_ned_m": truth["pos_ned_m"],
            "q_wxyz": truth["q_wxyz"],
            "tilt_deg": math.degrees(math.hypot(roll, pitch)),
            "speed_m_s": speed,
            "armed": status["armed"],
            "landed": status["landed"],
            "touching_roof": on_roof,
            "touching_ground": on_ground,
            "resting_on_roof": bool(on_roof)
            and not on_ground
            and not status["armed"]
            and speed < REST_SPEED_M_S,
        },
        "autopilot": {
            "mode": status["mode"],
            "failsafe_latched": status["failsafe_latched"],
            "setpoints": status["setpoints"],
            "commands": len(status["commands"]),
            # ARM_DISARM with param1 1: what a mission that took off sent (a refused start sends none)
            "arm_commands": sum(
                1 for _, c, p in status["commands"] if c == mav.MAV_CMD_COMPONENT_ARM_DISARM and p[0] == 1
            ),
            "arm_force_commands": status["arm_force_commands"],
        },
        "pacing": {"slip_s": status["slip_s"], "max_lag_s": status["max_lag_s"]},
    }


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Atomically: a reader never sees half a summary."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def serve(
    vehicle: VehicleConfig,
    scenario: Scenario,
    *,
    mavlink_port: int,
    servo_link: Path,
    summary: Path | None,
    above_roof_m: float,
    out: TextIO = sys.stdout,
    dead_servos: tuple[int, ...] = (),
    params: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Serve the world until SIGINT/SIGTERM; its summary (also written to `summary` when given)."""
    check_link_path(servo_link)
    if summary is not None:
        check_summary_path(summary)
    bridge = MavlinkBridge(vehicle, scenario, mavlink_port)
    for name, value in (params or {}).items():
        try:
            bridge.link.set_param(name, value)
        except KeyError as exc:
            bridge.close()
            raise ConfigError([f"--param {name}: {exc.args[0]}"]) from None
    stopped: list[str] = []

    def on_signal(sig: int, _frame: object) -> None:
        stopped.append(signal.Signals(sig).name)
        bridge.stop()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    sys.setswitchinterval(0.0005)  # the emulator thread must answer the bus within a few ms
    try:
        pty = bridge.start()
        for sid in dead_servos:
            assert bridge.emu is not None
            bridge.emu.faults(sid).silent = True
        make_link(pty, servo_link)
        start = probe_start_ned_m(scenario, above_roof_m)
        name = f"{scenario.name} (seed {scenario.seed})"
        print(f"world: scenario {name}, real time; SIGINT or SIGTERM ends it", file=out)
        print(f"MAVLink: udpin://127.0.0.1:{mavlink_port} (flight.url; the world sends there)", file=out)
        print(f"servos: {pty}, linked at {servo_link} (arms.port)", file=out)
        print(f"roof probing start: approach.probe_start_ned_m {[round(v, 3) for v in start]}", file=out)
        out.flush()
        bridge.serve(until_stopped=True)
        result = world_summary(bridge, stopped[0] if stopped else None)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bridge.close()
        if servo_link.is_symlink():
            servo_link.unlink(missing_ok=True)
    if summary is not None:
        write_json(summary, result)
        print(f"summary: {summary}", file=out)
    return result
