"""Scenario models and loading (pure pydantic; YAML in sim/scenarios/, shipped as package data)."""

from uamflight_sim.scenario.models import (
    SCENARIO_DIR,
    BatteryFaults,
    CurrentFaults,
    FalseContact,
    FaultsConfig,
    Gust,
    GyroFaults,
    MismatchConfig,
    NoiseConfig,
    RoofConfig,
    RoofFaults,
    Scenario,
    ServoBusFaults,
    StartConfig,
    load_scenario,
)

__all__ = [
    "SCENARIO_DIR",
    "BatteryFaults",
    "CurrentFaults",
    "FalseContact",
    "FaultsConfig",
    "Gust",
    "GyroFaults",
    "MismatchConfig",
    "NoiseConfig",
    "RoofConfig",
    "RoofFaults",
    "Scenario",
    "ServoBusFaults",
    "StartConfig",
    "load_scenario",
]
