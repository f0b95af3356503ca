"""`uamflight plot RUN_DIR`: the per-run figures (torque vs time, YZ path with planes) of one logged run.

RUN_DIR is what `uamflight sim --log RUN_DIR` (or a campaign's runs/<id>/) wrote: summary.json + trace.json.
Exit 0 written, 1 matplotlib missing, 2 bad run directory.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def add_parser(sub: Any) -> None:
    p = sub.add_parser("plot", help="figures of one logged SITL run (torque vs time, YZ path and planes)")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="directory written by `uamflight sim --log`")
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="where the PNGs go (default: RUN_DIR)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.run_dir.is_dir():
        print(f"uamflight plot: error: {args.run_dir}: not a directory", file=sys.stderr)
        return 2
    try:
        from uamflight_sim.campaign.plots import PlotInputError, run_figures
    except ImportError as exc:
        print(f"uamflight plot: needs matplotlib (pip install 'uamflight[plot]'): {exc}", file=sys.stderr)
        return 1
    try:
        paths = run_figures(args.run_dir, args.out)
    except PlotInputError as exc:
        print(f"uamflight plot: error: {exc}", file=sys.stderr)
        return 2
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        print(
            f"uamflight plot: error: {args.run_dir}: trace.json lacks what the figures need: {exc!r}",
            file=sys.stderr,
        )
        return 2
    for p in paths:
        print(p)
    return 0
