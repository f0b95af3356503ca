"""`uamflight run`: the application on the drone (what the systemd service starts).

Exit 0: the mission ended with the vehicle down (landed on the roof, or stopped by SIGTERM/SIGINT);
3: the mission aborted and the vehicle came down safely (the reason is logged); 1: failed; 2: bad config;
4: the preflight checklist (`uamflight preflight`) failed, nothing took off (each failed item is logged).
The service does not restart on 1-4 (a restart would fly a new mission, or loop a refused start into
one); see systemd/uamflight.service.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

DEFAULT_CONFIG = Path("/etc/uamflight/flight.yaml")


def add_parser(sub: Any) -> None:
    p = sub.add_parser("run", help="run the mission on the drone (MAVSDK + Feetech; the systemd service)")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="app config (flight.yaml)")
    p.add_argument(
        "--state-dir",
        metavar="DIR",
        help="where the crash marker lives (default $STATE_DIRECTORY, set by systemd; none: no marker)",
    )
    # Test hook (hidden): from mission time S on, the mission's awaits hang for W wall seconds.
    p.add_argument("--debug-stall-at", type=float, metavar="S", help=argparse.SUPPRESS)
    p.add_argument("--debug-stall-for", type=float, metavar="W", default=5.0, help=argparse.SUPPRESS)
    # Bench hook (hidden): the loop's CPU by component, as JSON at PATH when the run ends (bench app).
    p.add_argument("--debug-loop-profile", type=Path, metavar="PATH", help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from uamflight.app import run_app

    hook = None
    if args.debug_stall_at is not None:
        from uamflight.debug.stall import stall_hook

        hook = stall_hook(args.debug_stall_at, args.debug_stall_for)
    profile = None
    if args.debug_loop_profile is not None:
        from uamflight.debug.loop_profile import LoopProfile

        profile = LoopProfile()
        profile.install()
    try:
        return run_app(args.config, args.state_dir, hook)
    finally:
        if profile is not None:
            profile.uninstall()
            profile.write(args.debug_loop_profile)
