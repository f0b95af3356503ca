"""`uamflight sitl serve`: the wire-level world for `uamflight run` (see uamflight_sim.wire.serve).

Terminal 1: `uamflight sitl serve`; terminal 2: `uamflight run --config config/sitl-wire.yaml`;
terminal 3: `uamflight monitor`. Exit 0 after SIGINT/SIGTERM (the summary written), 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from uamflight.config import CONFIG_DIR

# The link's default without importing the world (the CLI's start-up stays fast).
DEFAULT_SERVO_LINK = Path("/tmp/uamflight-sitl-servos")

DEFAULT_SCENARIO = "paper-20.6"


def add_parser(sub: Any) -> None:
    p = sub.add_parser("sitl", help="the wire-level SITL world on its own, for `uamflight run` to fly")
    ssub = p.add_subparsers(dest="sitl_command", metavar="ACTION", required=True)
    s = ssub.add_parser(
        "serve",
        help="serve a PX4-like autopilot on MAVLink/UDP and the six servos on a pty, in real time, "
        "until SIGINT/SIGTERM",
        description="The world of `uamflight sim --wire` without its app: fly it with "
        "`uamflight run --config config/sitl-wire.yaml` from a second terminal.",
    )
    s.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        default=DEFAULT_SCENARIO,
        help=f"scenario YAML or a name in sim/scenarios/ (default {DEFAULT_SCENARIO}, the roof "
        "config/sitl-wire.yaml's approach is set for)",
    )
    s.add_argument("--seed", type=int, metavar="N", help="noise seed (default: the scenario's)")
    s.add_argument(
        "--mavlink-port",
        type=int,
        metavar="N",
        default=14540,
        help="the app's MAVLink UDP port: the world sends there, the app listens (udpin://...:N; "
        "default 14540, PX4 SITL's)",
    )
    s.add_argument(
        "--servo-link",
        type=Path,
        metavar="PATH",
        default=DEFAULT_SERVO_LINK,
        help="a symbolic link to the servo pty, the app config's arms.port (default %(default)s)",
    )
    s.add_argument(
        "--summary", type=Path, metavar="FILE", help="write what the world saw here as JSON at the end"
    )
    s.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml", help="vehicle config")
    s.add_argument(
        "--dead-servo",
        type=int,
        action="append",
        default=[],
        metavar="ID",
        help="this servo never answers (a cut cable; repeatable)",
    )
    s.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an autopilot parameter set to VALUE (a misconfigured PX4; repeatable)",
    )
    s.set_defaults(func=run_serve)


def _params(pairs: list[str]) -> dict[str, float]:
    from uamflight.errors import ConfigError

    out: dict[str, float] = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = float("nan")
        if not sep or not name or not math.isfinite(v):
            raise ConfigError([f"uamflight sitl serve: error: --param must be NAME=NUMBER, got {pair!r}"])
        out[name] = v
    return out


def run_serve(args: argparse.Namespace) -> int:
    from uamflight.config import load_mission, load_vehicle
    from uamflight.errors import ConfigError
    from uamflight_sim.scenario import load_scenario
    from uamflight_sim.wire.serve import serve

    if not 1024 <= args.mavlink_port <= 65535:
        raise ConfigError(["uamflight sitl serve: error: --mavlink-port must be within 1024..65535"])
    if args.seed is not None and not 0 <= args.seed <= 2**32 - 1:
        raise ConfigError(["uamflight sitl serve: error: --seed must be within 0..4294967295"])
    params = _params(args.param)
    vehicle = load_vehicle(args.vehicle)
    ids = {s.id for arm in vehicle.arms.values() for s in arm.servos}
    for sid in args.dead_servo:
        if sid not in ids:
            raise ConfigError(
                [
                    f"uamflight sitl serve: error: --dead-servo {sid}: not a servo ID of the vehicle "
                    f"({', '.join(map(str, sorted(ids)))})"
                ]
            )
    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario = scenario.model_copy(update={"seed": args.seed})
    above = load_mission(CONFIG_DIR / "mission.yaml").approach.above_roof_m
    serve(
        vehicle,
        scenario,
        mavlink_port=args.mavlink_port,
        servo_link=args.servo_link,
        summary=args.summary,
        above_roof_m=above,
        dead_servos=tuple(args.dead_servo),
        params=params,
    )
    return 0
