"""`uamflight bench NAME [--json]`: the speed targets of the issues, measured on this machine."""

from __future__ import annotations

import argparse
import importlib
from typing import Any

# name -> (module with `run_bench(args) -> dict`, help)
BENCHES: dict[str, tuple[str, str]] = {
    "observer": ("uamflight.bench.observer", "observer + detector per-sample cost and replay rate"),
    "sim": ("sim.bench", "real-time factor of the PyBullet world (hover, resting on a roof)"),
    "servo": ("uamflight.backends.feetech.bench", "servo bus cycle rate against the emulator"),
    "telemetry": ("uamflight.telemetry.bench", "publish hand-off cost and loopback latency at 100 Hz"),
}


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bench", help="run a benchmark and print its numbers")
    p.add_argument("name", choices=sorted(BENCHES), help="which benchmark")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--quick", action="store_true", help="shorter run (less precise)")
    p.add_argument("--scenario", help="sim: fly the cases with this scenario's hardware and roof profile")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    module_name, _ = BENCHES[args.name]
    module = importlib.import_module(module_name)
    return int(module.run_bench(args))
