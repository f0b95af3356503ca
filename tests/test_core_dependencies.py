"""Every core dependency in pyproject.toml is installed and imports: a broken install is a failure here.

Tests of optional extras may skip when the extra is missing (`importorskip("matplotlib")`); a core
dependency must not, or a broken install would turn into a row of skips in a green run.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import re
import tomllib
from pathlib import Path

import pytest

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"
SIM_PYPROJECT = PYPROJECT.parent / "sim" / "pyproject.toml"  # the distribution uamflight-sim


def _core(pyproject: Path) -> list[str]:
    return [
        re.match(r"[A-Za-z0-9_.-]+", req).group(0)  # type: ignore[union-attr]
        for req in tomllib.loads(pyproject.read_text())["project"]["dependencies"]
    ]


CORE = _core(PYPROJECT)
# The suite runs the simulator too: a missing pybullet fails here rather than skipping the SITL tests.
SIM_CORE = [d for d in _core(SIM_PYPROJECT) if d != "uamflight"]


def _modules(dist: str) -> list[str]:
    norm = re.sub(r"[-_.]+", "-", dist).lower()
    return sorted(
        mod
        for mod, dists in md.packages_distributions().items()
        if not mod.startswith("_") and any(re.sub(r"[-_.]+", "-", d).lower() == norm for d in dists)
    )


def test_the_core_dependencies_are_listed() -> None:
    assert {"pymavlink", "eclipse-zenoh", "pyulog", "mavsdk", "numpy"} <= set(CORE), CORE
    assert "pybullet" not in CORE and SIM_CORE == ["pybullet"], (CORE, SIM_CORE)


@pytest.mark.parametrize("dist", CORE)
def test_a_core_dependency_is_installed_and_imports(dist: str) -> None:
    md.version(dist)  # PackageNotFoundError: not installed
    modules = _modules(dist)
    assert modules, f"{dist} is installed but provides no importable top-level module"
    for mod in modules:
        importlib.import_module(mod)


# pybullet's wheel carries more top-level modules (eglRenderer needs a GPU): its own module is the one used.
@pytest.mark.parametrize(("dist", "module"), [("pybullet", "pybullet"), ("uamflight-sim", "uamflight_sim")])
def test_the_simulator_and_its_dependency_are_installed_and_import(dist: str, module: str) -> None:
    assert dist == "uamflight-sim" or dist in SIM_CORE
    md.version(dist)
    assert module in _modules(dist)
    importlib.import_module(module)
