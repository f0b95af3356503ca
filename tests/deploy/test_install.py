"""deploy/install.sh and uninstall.sh into a root directory (--prefix): the tree, idempotence, kept edits."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
INSTALL = ROOT / "deploy" / "install.sh"
UNINSTALL = ROOT / "deploy" / "uninstall.sh"

EXPECTED = {
    "etc/systemd/system/uamflight.service",
    "etc/udev/rules.d/99-uamflight-servos.rules",
    "etc/uamflight/flight.yaml",
    "etc/uamflight/vehicle.yaml",
    "etc/uamflight/mission.yaml",
    "etc/uamflight/zenoh/vehicle.json5",
    "etc/uamflight/zenoh/ground-station.json5",
    "opt/uamflight/share/README.md",
}


def sh(script: Path, *args: str) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(["bash", str(script), *args], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def listing(root: Path) -> dict[str, str]:
    """Relative path -> sha256 and mode of every file (the checksum listing)."""
    return {
        str(p.relative_to(root)): f"{hashlib.sha256(p.read_bytes()).hexdigest()} {p.stat().st_mode:o}"
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_install_tree_and_idempotent(tmp_path: Path) -> None:
    first = sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")
    files = listing(tmp_path)
    px4 = {"opt/uamflight/share/PX4.md"} if (ROOT / "deploy/PX4.md").exists() else set()
    assert set(files) == EXPECTED | px4
    assert (tmp_path / "etc/uamflight/flight.yaml").read_bytes() == (ROOT / "config/flight.yaml").read_bytes()
    assert (tmp_path / "etc/systemd/system/uamflight.service").read_bytes() == (
        ROOT / "systemd/uamflight.service"
    ).read_bytes()
    # With a prefix nothing touches the system: the system steps are printed, not run.
    assert "would run: systemctl daemon-reload" in first.stdout
    assert "would run: udevadm control --reload-rules" in first.stdout
    second = sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")
    assert listing(tmp_path) == files
    assert "nothing changed" in second.stdout and "daemon-reload" not in second.stdout


def test_edited_configs_survive_a_reinstall(tmp_path: Path) -> None:
    sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")
    mission = tmp_path / "etc/uamflight/mission.yaml"
    edited = mission.read_text() + "\n# tuned on the field\n"
    mission.write_text(edited)
    r = sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")
    assert mission.read_text() == edited
    new = tmp_path / "etc/uamflight/mission.yaml.new"
    assert new.read_bytes() == (ROOT / "config/mission.yaml").read_bytes()
    assert "keep edited" in r.stdout
    after = listing(tmp_path)
    sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")  # and that state is stable too
    assert listing(tmp_path) == after


def test_dry_run_changes_nothing(tmp_path: Path) -> None:
    r = sh(INSTALL, "--prefix", str(tmp_path), "--no-venv", "--dry-run")
    assert listing(tmp_path) == {}
    assert "would run: install" in r.stdout


def test_uninstall_keeps_configs_unless_purge(tmp_path: Path) -> None:
    sh(INSTALL, "--prefix", str(tmp_path), "--no-venv")
    (tmp_path / "var/log/uamflight").mkdir(parents=True)
    (tmp_path / "var/log/uamflight/flight-1.mcap").write_bytes(b"log")
    sh(UNINSTALL, "--prefix", str(tmp_path))
    left = set(listing(tmp_path))
    assert not (tmp_path / "opt/uamflight").exists()
    assert not (tmp_path / "etc/systemd/system/uamflight.service").exists()
    assert {"etc/uamflight/flight.yaml", "var/log/uamflight/flight-1.mcap"} <= left
    sh(UNINSTALL, "--prefix", str(tmp_path), "--purge")
    assert listing(tmp_path) == {}
