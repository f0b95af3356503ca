"""`uamflight bench NAME [--json]`: the speed targets of the issues, measured on this machine."""

from __future__ import annotations

import argparse
import importlib
from typing import Any

from uamflight import plugins

# name -> (module with `run_bench(args) -> dict`, help); the simulator adds `sim` (the real-time factor of
# the PyBullet world), `app` (what `uamflight run` costs, flying the wire world) and `log` (what the flight
# log costs a SITL run) by entry point, group
# `uamflight.bench`.
BENCHES: dict[str, tuple[str, str]] = {
    "observer": ("uamflight.bench.observer", "observer + detector per-sample cost and replay rate"),
    "servo": ("uamflight.backends.feetech.bench", "servo bus cycle rate against the emulator"),
    "telemetry": ("uamflight.telemetry.bench", "publish hand-off cost and loopback latency at 100 Hz"),
}


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bench", help="run a benchmark and print its numbers")
    names = sorted({*BENCHES, *plugins.entries("uamflight.bench"), "sim", "app", "log"})
    p.add_argument("name", choices=names, help="which benchmark")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--quick", action="store_true", help="shorter run (less precise)")
    p.add_argument("--scenario", help="sim: fly the cases with this scenario's hardware and roof profile")
    p.add_argument(
        "--link",
        choices=("udp", "serial"),
        default="udp",
        help="app: the autopilot link, the world's UDP or a serial line (a pty relay, as TELEM2 on a UART)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.name in BENCHES:
        module = importlib.import_module(BENCHES[args.name][0])
    else:
        module = plugins.load("uamflight.bench", args.name, f"`uamflight bench {args.name}`")
    return int(module.run_bench(args))
