"""The simulator reaches `uamflight` by entry point only: present, its commands work; absent, they explain.

Absence is made by emptying what `uamflight.plugins` read from the installed metadata; the wheel test
(tests/deploy/test_wheel.py) checks the same against a real install without the simulator.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from uamflight import plugins
from uamflight.cli import main
from uamflight.config import CONFIG_DIR

ROOT = Path(__file__).resolve().parents[2]
HINT = "pip install -e ./sim"


@pytest.fixture
def no_sim(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plugins, "entries", lambda group: {})


def test_the_simulators_entry_points_are_installed() -> None:
    assert set(plugins.entries("uamflight.commands")) == {"sim", "campaign", "plot", "sitl"}
    assert set(plugins.entries("uamflight.bench")) == {"sim", "app", "log"}
    (sim,) = plugins.entries("uamflight.backends").values()
    assert sim.value == "uamflight_sim.inprocess.sitl:open_sim"
    assert plugins.load("uamflight.models", "scenario", "x").__name__ == "Scenario"


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "--slope", "20.6", "--json"],
        ["campaign", "run", "sim/scenarios/paper.yaml"],
        ["plot", "runs/x"],
        ["sitl", "serve"],
        ["bench", "sim"],
        ["bench", "app"],
        ["run", "--config", str(CONFIG_DIR / "sitl.yaml")],
        ["config", "check", str(ROOT / "sim/scenarios/paper-20.6.yaml")],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_without_the_simulator_a_command_that_needs_it_says_how_to_install_it(
    no_sim: None, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert HINT in err and "uamflight-sim" in err, err
    assert "Traceback" not in err


def test_without_the_simulator_the_drones_commands_and_configs_still_work(
    no_sim: None, capsys: pytest.CaptureFixture[str]
) -> None:
    files = [str(CONFIG_DIR / f) for f in ("vehicle.yaml", "mission.yaml", "flight.yaml", "sitl.yaml")]
    assert main(["config", "check", *files]) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert main(["config", "schema"]) == 0
    assert set(json.loads(capsys.readouterr().out)) == {"vehicle", "mission", "app"}


def test_the_cli_does_not_import_the_simulator_to_start() -> None:
    import subprocess

    code = (
        "import sys, uamflight.cli as c; c.build_parser(); print([m for m in sys.modules if 'pybullet' in m])"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr
