"""The drone's distribution installed as the drone gets it (`pip install <repo>`, not editable) into a fresh
venv: no simulator in it, its default configs read from the package, the simulator's commands explained.

Slow (a venv and a wheel build, about a minute); offline: pip takes the dependencies from its cache and
the local index, as deploy/install.sh's `pip install $SRC` does.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HINT = "pip install -e ./sim"

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("venv")]


@pytest.fixture(scope="module")
def drone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """bin/ of a venv holding `uamflight` (and its dependencies) only."""
    base = tmp_path_factory.mktemp("drone")
    # A fresh checkout: the build writes build/ and *.egg-info into the source (and a stale build/lib would
    # ship); the relative symlinks (uamflight/defaults -> ../config) are kept as links.
    src = base / "src"
    junk = shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "__pycache__", ".*_cache", "runs", "out"
    )
    shutil.copytree(ROOT, src, symlinks=True, ignore=junk)
    env_dir = base / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    r = subprocess.run(
        [str(env_dir / "bin/python"), "-m", "pip", "install", "--quiet", str(src)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    return env_dir / "bin"


def _run(drone: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(
        list(args), capture_output=True, text=True, timeout=120, check=False, cwd=cwd, env=env
    )


def _py(drone: Path, code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return _run(drone, str(drone / "python"), "-c", code, cwd=cwd)


@pytest.mark.parametrize("module", ["uamflight_sim", "sim", "pybullet"])
def test_the_drone_has_no_simulator(drone: Path, module: str, tmp_path: Path) -> None:
    r = _py(drone, f"import {module}", tmp_path)
    assert r.returncode == 1 and "ModuleNotFoundError" in r.stderr, r.stdout + r.stderr


def test_the_installed_package_is_the_drones_only(drone: Path, tmp_path: Path) -> None:
    code = (
        "import importlib.metadata as md, json, uamflight\n"
        "files = [str(f) for f in md.files('uamflight')]\n"
        "print(uamflight.__file__)\n"
        "top = {f.split('/')[0] for f in files if not f.startswith(('uamflight-', '../'))}\n"
        "print(json.dumps(sorted(top)))\n"
        "print(json.dumps(sorted(f for f in files if f.startswith('uamflight/defaults/'))))\n"
    )
    r = _py(drone, code, tmp_path)
    assert r.returncode == 0, r.stderr
    where, top, defaults = r.stdout.splitlines()
    assert str(ROOT) not in where and "site-packages" in where  # the wheel, not the checkout
    assert json.loads(top) == ["uamflight"]  # no `sim`, no `uamflight_sim`
    assert json.loads(defaults) == sorted(
        f"uamflight/defaults/{p.name}" for p in (ROOT / "config").glob("*.yaml")
    )


def test_the_shipped_configs_load_by_default_from_anywhere(drone: Path, tmp_path: Path) -> None:
    code = (
        "from uamflight.config import CONFIG_DIR, load_app, load_mission, load_vehicle\n"
        "v, m, a = load_vehicle(), load_mission(), load_app()\n"
        "print(CONFIG_DIR); print(v.name, a.flight.type)\n"
    )
    r = _py(drone, code, tmp_path)
    assert r.returncode == 0, r.stderr
    config_dir = Path(r.stdout.splitlines()[0])
    assert not config_dir.is_relative_to(ROOT) and config_dir.is_dir()
    files = sorted(str(p) for p in config_dir.glob("*.yaml"))
    assert [Path(f).name for f in files] == sorted(p.name for p in (ROOT / "config").glob("*.yaml"))
    for f in files:
        assert Path(f).read_bytes() == (ROOT / "config" / Path(f).name).read_bytes()  # copies, not links
    c = _run(drone, str(drone / "uamflight"), "config", "check", *files, cwd=tmp_path)
    assert c.returncode == 0, c.stdout + c.stderr
    assert c.stdout.count(": ok: ") == len(files)


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "--slope", "20.6"],
        ["campaign", "run", "x.yaml"],
        ["bench", "sim"],
        ["run", "--config", "SITL"],
    ],
    ids=lambda a: a[0],
)
def test_the_simulators_commands_say_how_to_install_it(drone: Path, argv: list[str], tmp_path: Path) -> None:
    if argv[-1] == "SITL":
        sitl = _py(
            drone, "from uamflight.config import CONFIG_DIR; print(CONFIG_DIR / 'sitl.yaml')", tmp_path
        )
        argv = [*argv[:-1], sitl.stdout.strip()]
    r = _run(drone, str(drone / "uamflight"), *argv, cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert HINT in r.stderr and "uamflight-sim" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
