"""What other distributions add to `uamflight`, by entry point; today the simulator (uamflight-sim).

Groups: `uamflight.commands` (a module with `add_parser(subparsers)`), `uamflight.bench` (a module with
`run_bench(args)`), `uamflight.backends` (`open_<type>(vehicle, stack) -> Backends` for `flight: {type:
...}`), `uamflight.models` (the pydantic model of a YAML kind `uamflight config check` knows). uamflight
never imports the simulator by name: without it installed, the names below are simply absent.
"""

from __future__ import annotations

from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from uamflight.errors import ConfigError

SIM_DIST = "uamflight-sim"
SIM_INSTALL = "pip install -e ./sim (from the repository root), or make sim"
#: What the simulator provides, so their absence is explained rather than a bare "invalid choice".
SIM_COMMANDS = ("sim", "campaign", "plot", "sitl")


@cache
def entries(group: str) -> dict[str, EntryPoint]:
    """The entry points of `group` by name: one scan of the installed metadata per group and process (a
    few ms; the CLI reads two groups at start-up)."""
    return {ep.name: ep for ep in entry_points(group=group)}


def sim_missing(what: str) -> str:
    return f"{what} needs the simulator ({SIM_DIST}), which is not installed: {SIM_INSTALL}"


def load(group: str, name: str, what: str) -> Any:
    """The object entry point `name` of `group` names; ConfigError with the install hint when absent."""
    ep = entries(group).get(name)
    if ep is None:
        raise ConfigError([sim_missing(what)])
    return ep.load()
