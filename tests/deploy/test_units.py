"""The systemd unit, the udev rule, the Zenoh configs and the shell scripts: static checks that can fail."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import zenoh  # a core dependency: missing is a failure (test_core_dependencies), not a skip

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "uamflight.service"
RULES = ROOT / "deploy" / "99-uamflight-servos.rules"


def _verify(unit_text: str, tmp_path: Path) -> str:
    """`systemd-analyze verify` output (it exits 0 even on parse errors: the output is the verdict)."""
    # verify needs ExecStart to exist: point it at a real binary, keep the arguments.
    exe = Path(shutil.which("true") or "/bin/true").resolve()
    text = re.sub(r"^ExecStart=\S+", f"ExecStart={exe}", unit_text, flags=re.M)
    path = tmp_path / "uamflight.service"
    path.write_text(text)
    r = subprocess.run(
        ["systemd-analyze", "verify", str(path)], capture_output=True, text=True, timeout=60, check=False
    )
    return (r.stdout + r.stderr).strip() + ("" if r.returncode == 0 else f"\nexit {r.returncode}")


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_unit_verifies_clean(tmp_path: Path) -> None:
    assert _verify(UNIT.read_text(), tmp_path) == ""
    # The check itself can fail: a typo in a key is reported.
    broken = UNIT.read_text().replace("WatchdogSec=", "WatchdogSecs=")
    assert "WatchdogSecs" in _verify(broken, tmp_path)


def _settings(text: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in text.splitlines():
        if line and not line.startswith(("#", "[")) and "=" in line:
            k, _, v = line.partition("=")
            out.setdefault(k, []).append(v)
    return out


def test_unit_has_the_service_contract() -> None:
    s = _settings(UNIT.read_text())
    one = {k: v[-1] for k, v in s.items()}
    assert one["Type"] == "notify" and one["NotifyAccess"] == "main"
    assert int(one["WatchdogSec"]) >= 10  # >= 2x the longest heartbeat gap (an autopilot command, 5 s)
    assert int(one["TimeoutStopSec"]) >= 120  # time to fly home and land
    assert one["KillMode"] == "mixed" and one["Restart"] == "on-failure"
    assert {"1", "2", "3", "4"} <= set(one["RestartPreventExitStatus"].split())  # 4: preflight refused
    assert one["User"] == "uamflight" and "dialout" in one["SupplementaryGroups"]
    assert one["CapabilityBoundingSet"] == "" and one["NoNewPrivileges"] == "yes"
    assert one["ProtectSystem"] == "strict" and one["DevicePolicy"] == "closed"
    assert "/dev/uamflight-servos rw" in s["DeviceAllow"]
    assert one["ExecStart"] == "/opt/uamflight/venv/bin/uamflight run --config /etc/uamflight/flight.yaml"


_UDEV_TOKEN = re.compile(r'^(?P<key>[A-Z_]+)(\{(?P<attr>[^}]+)\})?(?P<op>==|!=|\+=|:=|=)"(?P<value>[^"]*)"$')
_MATCH_KEYS = {"SUBSYSTEM", "ACTION", "ATTRS", "DRIVER", "DRIVERS", "KERNEL"}
_ASSIGN_KEYS = {"SYMLINK", "GROUP", "MODE", "ENV", "ATTR"}


def _udev_rules() -> list[dict[str, tuple[str, str]]]:
    rules = []
    for line in RULES.read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        rule: dict[str, tuple[str, str]] = {}
        for token in (t.strip() for t in line.split(", ")):
            m = _UDEV_TOKEN.match(token)
            assert m is not None, f"bad udev token {token!r} in {line!r}"
            key = m["key"] + (f"{{{m['attr']}}}" if m["attr"] else "")
            is_match = m["op"] in ("==", "!=")
            assert m["key"] in (_MATCH_KEYS if is_match else _ASSIGN_KEYS), token
            rule[key] = (m["op"], m["value"])
        rules.append(rule)
    return rules


def test_udev_rule_names_every_adapter() -> None:
    rules = _udev_rules()
    adapters = {("1a86", "7523"), ("1a86", "55d3"), ("10c4", "ea60"), ("0403", "6001"), ("0403", "6015")}
    named = {
        (r["ATTRS{idVendor}"][1], r["ATTRS{idProduct}"][1])
        for r in rules
        if r.get("SYMLINK", ("", ""))[1] == "uamflight-servos"
    }
    assert named == adapters
    for r in rules:
        if "SYMLINK" in r:
            assert r["GROUP"] == ("=", "dialout") and r["MODE"] == ("=", "0660")
            assert r["ENV{ID_MM_DEVICE_IGNORE}"] == ("=", "1")
    latency = [r for r in rules if "ATTR{latency_timer}" in r]
    assert len(latency) == 1 and latency[0]["ATTR{latency_timer}"] == ("=", "1")
    assert latency[0]["SUBSYSTEM"] == ("==", "usb-serial") and latency[0]["DRIVER"] == ("==", "ftdi_sio")


@pytest.mark.skipif(shutil.which("udevadm") is None, reason="udevadm not installed")
def test_udev_rule_verifies(tmp_path: Path) -> None:
    r = subprocess.run(["udevadm", "verify", str(RULES)], capture_output=True, text=True, check=False)
    if r.returncode != 0 and "verify" in r.stderr and "nknown" in r.stderr:
        pytest.skip("udevadm verify needs systemd >= 254")
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("name", ["vehicle.json5", "ground-station.json5"])
def test_zenoh_configs_load(name: str, tmp_path: Path) -> None:
    cfg = zenoh.Config.from_file(str(ROOT / "deploy" / "zenoh" / name))
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    assert '"user"' in cfg.get_json("transport/auth/usrpwd")
    # The loader is strict, so the check can fail: an unknown key is an error.
    bad = tmp_path / name
    bad.write_text((ROOT / "deploy" / "zenoh" / name).read_text().replace("scouting:", "scoutin:"))
    with pytest.raises(zenoh.ZError):
        zenoh.Config.from_file(str(bad))


def test_vehicle_router_denies_by_default() -> None:
    cfg = zenoh.Config.from_file(str(ROOT / "deploy" / "zenoh" / "vehicle.json5"))
    assert cfg.get_json("access_control/enabled") == "true"
    assert cfg.get_json("access_control/default_permission") == '"deny"'


@pytest.mark.skipif(shutil.which("shellcheck") is None, reason="shellcheck not installed")
def test_shell_scripts_are_shellcheck_clean() -> None:
    scripts = [str(ROOT / "deploy" / "install.sh"), str(ROOT / "deploy" / "uninstall.sh")]
    r = subprocess.run(["shellcheck", *scripts], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout
