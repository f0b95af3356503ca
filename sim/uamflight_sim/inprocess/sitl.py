"""The in-process simulator as an app backend (`flight: {type: sim}`, `arms: {type: sim}`; tests only).

`uamflight.backends.open_backends` finds `open_sim` by entry point (group `uamflight.backends`, name
`sim`), never on the drone. `mission_for` is the scenario's part of the mission config (the probing start
above its roof), for every SITL root; `override_mission` a campaign set's changes to the method.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from typing import Any

from uamflight.backends import Backends
from uamflight.config import MissionConfig, VehicleConfig
from uamflight_sim.inprocess.backend import SimBackend
from uamflight_sim.scenario import Scenario


def probe_start_ned_m(scenario: Scenario, above_roof_m: float) -> tuple[float, float, float]:
    """Where probing starts for this scenario's roof: its own start, or `above_roof_m` over the roof's
    top-surface centre (the operator who knows where the roof is)."""
    if scenario.probe_start_ned_m is not None:
        return scenario.probe_start_ned_m
    cx, cy, cz = scenario.roof.center_ned_m
    return (cx, cy, cz - above_roof_m)


def mission_for(scenario: Scenario, cfg: MissionConfig, mode_3d: str | None) -> MissionConfig:
    """The mission config with the scenario's probing start and an optional 3-D mode.

    The start is the scenario's own if it has one, else the mission's `approach.above_roof_m` above the
    roof's top-surface centre (the operator who knows where the roof is).
    """
    start = probe_start_ned_m(scenario, cfg.approach.above_roof_m)
    approach = cfg.approach.model_copy(update={"probe_start_ned_m": start, "yaw_deg": scenario.start.yaw_deg})
    update: dict[str, Any] = {"approach": approach}
    if mode_3d is not None:
        update["mode_3d"] = cfg.mode_3d.model_copy(update={"enabled": mode_3d})
    return MissionConfig.model_validate(
        {**cfg.model_dump(), **{k: v.model_dump() for k, v in update.items()}}
    )


def override_mission(cfg: MissionConfig, overrides: Mapping[str, Any]) -> MissionConfig:
    """The mission config with dotted-key overrides (a campaign set's `mission:`, the method under test).

    Raises ValueError for a key the config does not have, pydantic's ValidationError for a bad value.
    """
    if not overrides:
        return cfg
    data = cfg.model_dump(mode="json")
    for key, value in overrides.items():
        node: Any = data
        parts = key.split(".")
        for i, part in enumerate(parts):
            if isinstance(node, list) and part.isdigit() and int(part) < len(node):
                idx: Any = int(part)
            elif isinstance(node, dict) and part in node:
                idx = part
            else:
                raise ValueError(f"mission key '{key}': '{'.'.join(parts[: i + 1])}' is not in the config")
            if i == len(parts) - 1:
                if isinstance(value, Mapping) and isinstance(node[idx], dict):
                    # A section given as a mapping changes the keys it names, as dotted keys would; a
                    # replaced section silently took every other key's pydantic default.
                    _merge(node[idx], value, key)
                else:
                    node[idx] = value
            else:
                node = node[idx]
    return MissionConfig.model_validate(data)


def _merge(node: dict[str, Any], changes: Mapping[str, Any], where: str) -> None:
    for k, v in changes.items():
        if k not in node:
            raise ValueError(f"mission key '{where}.{k}' is not in the config")
        if isinstance(v, Mapping) and isinstance(node[k], dict):
            _merge(node[k], v, f"{where}.{k}")
        else:
            node[k] = v


def open_sim(vehicle: VehicleConfig, stack: contextlib.AsyncExitStack) -> Backends:
    """The default scenario's world, lockstep on sim time; its physics is the one helper task."""
    scenario = Scenario()
    sb = SimBackend(vehicle, scenario)
    stack.callback(sb.close)
    return Backends(
        sb.flight,
        sb.arms,
        sb.clock,
        {"sim.physics": sb.run()},
        mission_config=lambda cfg: mission_for(scenario, cfg, None),
    )
