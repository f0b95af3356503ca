"""Shared fixtures: the repository's configs."""

from __future__ import annotations

import pytest

from uamflight.config import MissionConfig, VehicleConfig, load_mission, load_vehicle


@pytest.fixture(scope="session")
def vehicle() -> VehicleConfig:
    return load_vehicle()


@pytest.fixture(scope="session")
def mission() -> MissionConfig:
    return load_mission()
