"""`uamflight config check FILE...` and `uamflight config schema`."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from uamflight.config import AppConfig, MissionConfig, VehicleConfig, load_model, read_yaml
from uamflight.errors import ConfigError

# Which model a file is, by a key only that kind of file has at its top level.
_KINDS: tuple[tuple[str, str, type[BaseModel] | None], ...] = (
    ("app", "flight", AppConfig),
    ("vehicle", "arms", VehicleConfig),
    ("scenario", "roof", None),  # the simulator's model, by entry point (uamflight.models)
    ("mission", "", MissionConfig),
)


def _scenario_model() -> type[BaseModel]:
    from uamflight import plugins  # the model imports no pybullet

    model: type[BaseModel] = plugins.load("uamflight.models", "scenario", "checking a scenario file")
    return model


def _kind_of(path: Path, forced: str | None) -> tuple[str, type[BaseModel]]:
    if forced is not None:
        for kind, _, model in _KINDS:
            if kind == forced:
                return kind, model or _scenario_model()
    data, _ = read_yaml(path)
    keys = set(data) if isinstance(data, dict) else set()
    for kind, key, model in _KINDS:
        if key == "" or key in keys:
            return kind, model or _scenario_model()
    raise AssertionError("unreachable: the last kind matches every file")


def _summary(kind: str, cfg: Any) -> str:
    if isinstance(cfg, VehicleConfig):
        return (
            f"vehicle '{cfg.name}': {cfg.total_mass_kg:.3f} kg, {len(cfg.rotors)} rotors, "
            f"arms reach {cfg.arms['right'].reach_m:.3f} m, servo IDs "
            f"{[s.id for a in cfg.arms.values() for s in a.servos]}"
        )
    if isinstance(cfg, MissionConfig):
        return (
            f"mission: take-off {cfg.takeoff_altitude_m} m, threshold {cfg.detector.threshold_nm} N m on "
            f"{'/'.join(cfg.detector.axes)}, observer K {cfg.observer.gain_rad_s} rad/s, "
            f"max incline {cfg.landing.max_incline_deg} deg"
        )
    if isinstance(cfg, AppConfig):
        return f"app '{cfg.vehicle_id}': flight {cfg.flight.type}, arms {cfg.arms.type}"
    return f"{kind}: valid"


def add_parser(sub: Any) -> None:
    p = sub.add_parser("config", help="check config files, print their JSON schema")
    csub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    c = csub.add_parser("check", help="validate YAML files; exit 2 and list every problem if any")
    c.add_argument("files", nargs="+", type=Path, metavar="FILE")
    c.add_argument("--kind", choices=[k for k, _, _ in _KINDS], help="file kind (default: from its keys)")
    c.set_defaults(func=run_check)
    s = csub.add_parser("schema", help="print the JSON schema of every config model")
    s.set_defaults(func=run_schema)


def run_check(args: argparse.Namespace) -> int:
    failed = False
    for path in args.files:
        try:
            kind, model = _kind_of(path, args.kind)
            cfg = load_model(path, model)
        except ConfigError as exc:
            failed = True
            for line in exc.problems:
                print(line, file=sys.stderr)
            continue
        print(f"{path}: ok: {_summary(kind, cfg)}")
    return 2 if failed else 0


def run_schema(args: argparse.Namespace) -> int:
    models: dict[str, type[BaseModel]] = {
        "vehicle": VehicleConfig,
        "mission": MissionConfig,
        "app": AppConfig,
    }
    with contextlib.suppress(ConfigError):  # the simulator is not installed: no scenario schema
        models["scenario"] = _scenario_model()
    out = {name: model.model_json_schema() for name, model in models.items()}
    print(json.dumps(out, indent=2))
    return 0
