"""`uamflight telemetry schema`: the JSON schemas of every telemetry topic and of the commands."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_parser(sub: Any) -> None:
    p = sub.add_parser("telemetry", help="telemetry tools (message schemas)")
    tsub = p.add_subparsers(dest="telemetry_command", metavar="ACTION", required=True)
    s = tsub.add_parser("schema", help="print the JSON schema of every topic's message (one JSON object)")
    s.add_argument("--topic", default=None, help="only this topic (state, observer, ..., cmd/request)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from uamflight.telemetry.messages import schemas

    out = schemas()
    if args.topic is not None:
        if args.topic not in out:
            from uamflight.errors import ConfigError  # exit 2 (usage), like every unknown name

            raise ConfigError(
                [f"uamflight telemetry schema: unknown topic {args.topic!r} (known: {', '.join(out)})"]
            )
        print(json.dumps(out[args.topic], indent=2))
        return 0
    print(json.dumps(out, indent=2))
    return 0
