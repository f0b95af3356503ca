"""`uamflight` command line: one subcommand per module, imported lazily so `--help` stays fast.

Each command module defines `add_parser(subparsers)`, which registers its parser and sets
`func=run` with `run(args) -> int`. Top-level imports in those modules stay cheap (no pybullet,
matplotlib or mavsdk): heavy packages are imported inside `run`. Other distributions add commands by
entry point (group `uamflight.commands`: the simulator's `sim`, `campaign`, `plot`); when the simulator
is not installed, its commands say how to install it (exit 2).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Any

from uamflight import __version__, plugins
from uamflight.errors import ConfigError, UamError

# (module defining add_parser) in the order `--help` lists them, after the simulator's commands.
COMMAND_MODULES = (
    "uamflight.commands.run",
    "uamflight.commands.preflight",
    "uamflight.commands.config",
    "uamflight.commands.workspace",
    "uamflight.commands.bench",
    "uamflight.commands.servo",
    "uamflight.commands.telemetry",
    "uamflight.commands.monitor",
    "uamflight.commands.replay",
)

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uamflight",
        description="Flight software of a dual-arm aerial manipulator that lands on slanted roofs by touch.",
    )
    parser.add_argument("--version", action="version", version=f"uamflight {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    found = plugins.entries("uamflight.commands")
    for name in plugins.SIM_COMMANDS:
        if name in found:
            found[name].load().add_parser(sub)
        else:
            _add_missing(sub, name)
    for name, ep in found.items():
        if name not in plugins.SIM_COMMANDS:
            ep.load().add_parser(sub)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue  # a command whose module is not built yet is simply not offered
        module.add_parser(sub)
    return parser


def _add_missing(sub: Any, name: str) -> None:
    """`uamflight NAME ...` of the simulator without it installed: the install hint, exit 2."""
    # No option characters: every argument (`--slope 20`, `--help`) lands in `rest`, none is an error.
    p = sub.add_parser(name, help=f"(needs {plugins.SIM_DIST})", add_help=False, prefix_chars="\0")
    p.add_argument("rest", nargs=argparse.REMAINDER)

    def run(_args: argparse.Namespace) -> int:
        print(f"uamflight {name}: {plugins.sim_missing(f'`uamflight {name}`')}", file=sys.stderr)
        return EXIT_USAGE

    p.set_defaults(func=run)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(func(args))
    except ConfigError as exc:
        for line in exc.problems:
            print(line, file=sys.stderr)
        return EXIT_USAGE
    except UamError as exc:
        print(f"uamflight: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("uamflight: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
