"""`uamflight preflight --config FILE [--json]`: is the vehicle ready to fly this config?

The checklist of uamflight.preflight: the autopilot (heartbeat, firmware, the parameters the mission
relies on, measured stream rates, position estimate, on the ground), the servo bus (each configured ID
with its model, supply, temperature, torque, joint limits, stowed pose, the pivot separation) and this
computer (Zenoh listeners, log disk, clock). Exit 0 when every item passes, 1 when any fails, 2 on bad
input. `uamflight run` runs the same checklist before it takes off.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from uamflight.commands.run import DEFAULT_CONFIG

EXIT_OK, EXIT_FAILED = 0, 1


def add_parser(sub: Any) -> None:
    p = sub.add_parser("preflight", help="the checklist before a flight: autopilot, servo bus, this computer")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="app config (flight.yaml)")
    p.add_argument("--json", action="store_true", help="one JSON object: ok and every item")
    p.set_defaults(func=run)


def format_items(items: list[Any]) -> list[str]:
    """One line per item, and the fix under each that failed."""
    width = max((len(i.name) for i in items), default=0)
    lines = []
    for i in items:
        lines.append(f"{'PASS' if i.ok else 'FAIL'}  {i.group:<9} {i.name:<{width}}  {i.value}")
        if not i.ok:
            lines.append(f"      {'':<9} {'':<{width}}  expected {i.expect}; fix: {i.fix}")
    return lines


def run(args: argparse.Namespace) -> int:
    import asyncio
    import logging

    from uamflight.app import load_configs
    from uamflight.preflight.gather import run_checks

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    app, vehicle, _ = load_configs(args.config)
    items = asyncio.run(run_checks(app, vehicle))
    ok = all(i.ok for i in items)
    if args.json:
        print(json.dumps({"ok": ok, "items": [i.as_dict() for i in items]}, indent=2))
    else:
        print("\n".join(format_items(items)))
        failed = sum(not i.ok for i in items)
        print(
            f"preflight: {'all ' + str(len(items)) + ' passed' if ok else f'{failed} of {len(items)} failed'}"
        )
    return EXIT_OK if ok else EXIT_FAILED
