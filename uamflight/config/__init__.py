"""Pydantic models of every YAML file, and their loaders.

`load_vehicle(path)` gives the `VehicleConfig` whose `arms["right"]` / `arms["left"]` feed the arm model;
`load_mission(path)` the `MissionConfig`; `load_app(path)` the backends. All raise `ConfigError` with one
`FILE: path.to.field: message (line N)` entry per problem.
"""

from __future__ import annotations

from pathlib import Path

from uamflight.config.app import (
    AppConfig,
    FeetechArmsConfig,
    MavsdkFlightConfig,
    SimArmsConfig,
    SimFlightConfig,
    TelemetryConfig,
)
from uamflight.config.base import Strict
from uamflight.config.loader import load_model, read_yaml, shipped_dir
from uamflight.config.mission import (
    DetectorConfig,
    GyroFilterConfig,
    LandingConfig,
    LocalizationConfig,
    MissionConfig,
    ObserverConfig,
    SurfaceConfig,
)
from uamflight.config.probing import ProbingConfig
from uamflight.config.vehicle import (
    ARM_SIDES,
    ArmConfig,
    ArmSide,
    JointLimit,
    LandingGearConfig,
    RotorConfig,
    ServoConfig,
    ThrustModel,
    VehicleConfig,
)

#: The default configs (config/ in the repository), shipped in the package as `uamflight/defaults`.
CONFIG_DIR = shipped_dir("uamflight", "defaults")


def load_vehicle(path: str | Path = CONFIG_DIR / "vehicle.yaml") -> VehicleConfig:
    return load_model(path, VehicleConfig)


def load_mission(path: str | Path = CONFIG_DIR / "mission.yaml") -> MissionConfig:
    return load_model(path, MissionConfig)


def load_app(path: str | Path = CONFIG_DIR / "sitl.yaml") -> AppConfig:
    return load_model(path, AppConfig)


__all__ = [
    "ARM_SIDES",
    "CONFIG_DIR",
    "AppConfig",
    "ArmConfig",
    "ArmSide",
    "DetectorConfig",
    "FeetechArmsConfig",
    "GyroFilterConfig",
    "JointLimit",
    "LandingConfig",
    "LandingGearConfig",
    "LocalizationConfig",
    "MavsdkFlightConfig",
    "MissionConfig",
    "ObserverConfig",
    "ProbingConfig",
    "RotorConfig",
    "ServoConfig",
    "SimArmsConfig",
    "SimFlightConfig",
    "Strict",
    "SurfaceConfig",
    "TelemetryConfig",
    "ThrustModel",
    "VehicleConfig",
    "load_app",
    "load_mission",
    "load_model",
    "load_vehicle",
    "read_yaml",
    "shipped_dir",
]
