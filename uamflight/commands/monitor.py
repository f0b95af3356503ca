"""`uamflight monitor [--vehicle ID] [--connect ENDPOINT]`: live terminal view with abort/confirm keys."""

from __future__ import annotations

import argparse
import asyncio
from pathlib import Path
from typing import Any

from uamflight.telemetry.foxglove_live import add_foxglove_options


def add_parser(sub: Any) -> None:
    p = sub.add_parser("monitor", help="live terminal view of a vehicle (keys: a/c then y, q)")
    p.add_argument("--vehicle", default="sim", help="vehicle id (AppConfig.vehicle_id)")
    p.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh endpoint of the vehicle (repeatable; default tcp/127.0.0.1:7447)",
    )
    p.add_argument("--user", default=None, help="Zenoh usrpwd user")
    p.add_argument("--password-file", type=Path, default=None, help="file holding the Zenoh password")
    p.add_argument("--gs-id", default=None, help="this ground station's id (commands)")
    p.add_argument("--token-file", type=Path, default=None, help="file holding this station's command token")
    p.add_argument("--refresh-hz", type=float, default=10.0, help="screen refresh rate")
    add_foxglove_options(p, "the telemetry and the 3-D scene")
    p.add_argument(
        "--vehicle-config", type=Path, default=None, metavar="FILE", help="--foxglove: the arms' geometry"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math
    import re
    import sys

    if not (math.isfinite(args.refresh_hz) and 0.1 <= args.refresh_hz <= 100.0):
        print(
            f"uamflight monitor: error: --refresh-hz must be within 0.1..100, got {args.refresh_hz}",
            file=sys.stderr,
        )
        return 2
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,32}", args.vehicle):
        print(
            f"uamflight monitor: error: --vehicle {args.vehicle[:40]!r} is not a vehicle id", file=sys.stderr
        )
        return 2
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        print("uamflight monitor: error: --foxglove must be within 0..65535 (a TCP port)", file=sys.stderr)
        return 2
    from uamflight.groundstation.monitor import run_monitor
    from uamflight.telemetry.ground import GroundStationConfig
    from uamflight.telemetry.session import read_secret

    cfg = GroundStationConfig(
        connect=tuple(args.connect or ("tcp/127.0.0.1:7447",)),
        user=args.user,
        password=read_secret(str(args.password_file)) if args.password_file else None,
        ground_station_id=args.gs_id,
        token=read_secret(str(args.token_file)) if args.token_file else None,
    )
    live = None  # opened last: a bad argument above leaves no server behind
    if args.foxglove is not None:
        from uamflight.config import CONFIG_DIR, load_vehicle
        from uamflight.errors import ConfigError
        from uamflight.telemetry.foxglove_live import FoxgloveLive, FoxgloveUnavailable

        try:
            vehicle = load_vehicle(args.vehicle_config or CONFIG_DIR / "vehicle.yaml")
            live = FoxgloveLive(vehicle, host=args.foxglove_host, port=args.foxglove).start()
        except (ConfigError, FoxgloveUnavailable) as exc:
            print(f"uamflight monitor: error: {exc}", file=sys.stderr)
            return 2
    try:
        return asyncio.run(run_monitor(args.vehicle, cfg, args.refresh_hz, live))
    finally:
        if live is not None:
            live.stop()
