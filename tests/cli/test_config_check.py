"""`uamflight config check`: every malformed file gives exit 2 and a message naming the field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uamflight.cli import main
from uamflight.config import CONFIG_DIR

VEHICLE = yaml.safe_load((CONFIG_DIR / "vehicle.yaml").read_text())


def _vehicle_with(edit) -> str:  # type: ignore[no-untyped-def]
    import copy

    data = copy.deepcopy(VEHICLE)
    edit(data)
    return yaml.safe_dump(data)


def _set(path: str, value: object):  # type: ignore[no-untyped-def]
    def edit(d: dict) -> None:  # type: ignore[type-arg]
        keys = path.split(".")
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        last = keys[-1]
        if value is _DELETE:
            del d[last]
        elif isinstance(d, list):
            d[int(last)] = value
        else:
            d[last] = value

    return edit


_DELETE = object()

CASES = [
    ("wrong_type", _vehicle_with(_set("body_mass_kg", "heavy")), "body_mass_kg"),
    ("unknown_key", _vehicle_with(_set("colour", "red")), "colour"),
    ("missing_field", _vehicle_with(_set("thrust", _DELETE)), "thrust"),
    ("negative_mass", _vehicle_with(_set("body_mass_kg", -1.0)), "body_mass_kg"),
    ("nan", _vehicle_with(_set("thrust.thrust_per_command_n", float("nan"))), "thrust.thrust_per_command_n"),
    ("inf", _vehicle_with(_set("body_mass_kg", float("inf"))), "body_mass_kg"),
    (
        "limit_min_above_max",
        _vehicle_with(_set("arms.right.q3", {"min_rad": 1.0, "max_rad": -1.0})),
        "arms.right.q3",
    ),
    (
        "link_length_zero",
        _vehicle_with(_set("arms.left.link_lengths_m", [0.0, 0.33, 0.273])),
        "arms.left.link_lengths_m",
    ),
    ("duplicate_servo_id", _vehicle_with(_set("arms.left.servos.0.id", 11)), "duplicate servo IDs [11]"),
    ("unknown_arm", _vehicle_with(_set("arms.middle", VEHICLE["arms"]["left"])), "arms.middle"),
    ("bad_spin", _vehicle_with(_set("rotors.2.spin", "sideways")), "rotors.2.spin"),
    (
        "stowed_outside_limits",
        _vehicle_with(_set("arms.right.stowed_q_rad", [0.0, 2.0, 0.0])),
        "stowed_q_rad",
    ),
    ("servo_id_out_of_range", _vehicle_with(_set("arms.right.servos.1.id", 300)), "arms.right.servos.1.id"),
    ("asymmetric_inertia", _vehicle_with(_set("inertia_kg_m2.0", [0.072, 0.5, 0.0])), "symmetric"),
    ("huge_value", _vehicle_with(_set("body.length_m", 1e300)), "body.length_m"),
    ("empty_file", "", "empty"),
    ("not_yaml", "arms: [unclosed\n  - {a: 1\n", "not valid YAML"),
    ("not_a_mapping", "- 1\n- 2\n", "expected a mapping"),
]


@pytest.mark.parametrize(("name", "text", "needle"), CASES, ids=[c[0] for c in CASES])
def test_malformed_vehicle_exit_2_names_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, text: str, needle: str
) -> None:
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    rc = main(["config", "check", "--kind", "vehicle", str(f)])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err, err
    assert "Traceback" not in err
    for line in err.strip().splitlines():
        assert line.startswith(f"{f}: "), line


def test_broken_encoding(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "latin1.yaml"
    f.write_bytes("name: caf\xe9\n".encode("latin-1"))
    assert main(["config", "check", str(f)]) == 2
    assert "not UTF-8" in capsys.readouterr().err


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "check", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_line_numbers_are_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "m.yaml"
    f.write_text("takeoff_altitude_m: 1.1\ndetector:\n  threshold_nm: -3\n")
    assert main(["config", "check", "--kind", "mission", str(f)]) == 2
    assert "detector.threshold_nm" in (err := capsys.readouterr().err) and "(line 3)" in err


def test_shipped_configs_are_valid(capsys: pytest.CaptureFixture[str]) -> None:
    files = sorted(str(p) for p in CONFIG_DIR.glob("*.yaml"))
    assert main(["config", "check", *files]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok: ") == len(files)


def test_schema_is_json(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["config", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert {"vehicle", "mission", "app"} <= set(schema)


def test_help_lists_subcommands() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "uamflight.cli", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for cmd in ("config", "workspace", "bench"):
        assert cmd in out


def test_bad_cli_argument_is_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["config", "frobnicate"])
    assert exc.value.code == 2


def test_workspace_writes_two_pngs(tmp_path: Path) -> None:
    assert main(["workspace", "--out", str(tmp_path), "--samples", "20000"]) == 0
    for name in ("workspace_yz.png", "workspace_xz.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
