"""`uamflight workspace --out DIR`: the paper's workspace figure (YZ and XZ planes)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from uamflight.config import CONFIG_DIR, load_vehicle
from uamflight.errors import ConfigError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("workspace", help="plot the arms' workspace (two PNGs)")
    p.add_argument("--out", type=Path, default=Path("out/workspace"), help="output directory")
    p.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml", help="vehicle config")
    p.add_argument("--samples", type=int, default=200_000, help="joint samples (both arms)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 100 <= args.samples <= 5_000_000:
        raise ConfigError(["uamflight workspace: --samples must be between 100 and 5000000"])
    vehicle = load_vehicle(args.vehicle)
    try:
        from uamflight.plots import workspace_figures
    except ImportError as exc:
        print(f"uamflight workspace: needs matplotlib (pip install 'uamflight[plot]'): {exc}")
        return 1
    for path in workspace_figures(vehicle, args.out, args.samples):
        print(f"wrote {path}")
    return 0
