"""Bad YAML configs: every numeric field of every shipped file with wrong types, NaN/inf and huge values,
unknown keys at every level, broken encodings, deep nesting, alias bombs, recursive aliases, duplicate keys.

Each gives `ConfigError` whose lines are `FILE: path.to.field: message (line N)` (or a file-level line);
nothing else may escape the loader. Decided behaviour (uamflight/config/loader.py): duplicate keys are an
error (PyYAML keeps the last one silently), nesting is bounded at 64 levels, alias expansion at 200 000
values, integers beyond 4300 digits are refused.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from uamflight.config import CONFIG_DIR, AppConfig, MissionConfig, VehicleConfig, load_model
from uamflight.config.loader import MAX_DEPTH, MAX_EXPANDED_NODES, parse_value
from uamflight.errors import ConfigError
from uamflight_sim.scenario import Scenario

SHIPPED: dict[str, tuple[Path, type[BaseModel]]] = {
    "mission": (CONFIG_DIR / "mission.yaml", MissionConfig),
    "vehicle": (CONFIG_DIR / "vehicle.yaml", VehicleConfig),
    "app": (CONFIG_DIR / "flight.yaml", AppConfig),
    "scenario": (Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "paper-20.6.yaml", Scenario),
}


def _leaves(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[tuple[Any, ...], Any]]:
    out: list[tuple[tuple[Any, ...], Any]] = []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _leaves(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _leaves(v, (*prefix, i))
    else:
        out.append((prefix, data))
    return out


def _mappings(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if isinstance(data, dict) else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _mappings(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _mappings(v, (*prefix, i))
    return out


def _set(data: Any, path: tuple[Any, ...], value: Any) -> Any:
    d = copy.deepcopy(data)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


def _numeric_fields() -> list[tuple[str, tuple[Any, ...]]]:
    out = []
    for kind, (path, _) in SHIPPED.items():
        data = yaml.safe_load(path.read_text())
        for p, v in _leaves(data):
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                out.append((kind, p))
    return out


NUMERIC_FIELDS = _numeric_fields()
# Every numeric field of the shipped files refuses these (types, non-finite, absurd magnitudes).
BAD_NUMBERS: list[tuple[str, Any]] = [
    ("nan", float("nan")),
    ("inf", float("inf")),
    ("-inf", float("-inf")),
    ("huge", 1e300),
    ("-huge", -1e300),
    ("string", "twelve"),
    ("list", [1.0, 2.0]),
    ("map", {"value": 1.0}),
    ("null", None),
]


# Numeric fields whose null is a documented value: the scenario's default probing start, and the landing
# that does not wait for confidence (config/seed-baseline.yaml).
NULLABLE = {
    ("scenario", "probe_start_ned_m"),
    ("mission", "landing.max_incline_ci95_deg"),
    ("mission", "probing.refine_to_ci95_deg"),
    ("app", "log_rotate_mb"),  # null: one log file however long the flight
}


def _dotted(path: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in path)


def _expect_field_error(tmp_path: Path, kind: str, data: Any, field: tuple[Any, ...]) -> list[str]:
    model = SHIPPED[kind][1]
    f = tmp_path / f"{kind}.yaml"
    f.write_text(yaml.safe_dump(data, allow_unicode=True))
    with pytest.raises(ConfigError) as info:
        load_model(f, model)
    problems = info.value.problems
    assert problems and all(p.startswith(f"{f}: ") for p in problems)
    # The message names the field (or a parent: a model check like min < max is reported on the section).
    dotted = _dotted(field)
    assert any(
        dotted.startswith(p.split(": ")[1].split(" ")[0]) or p.split(": ")[1].startswith(dotted)
        for p in problems
    ), problems
    return problems


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=[b[0] for b in BAD_NUMBERS])
@pytest.mark.parametrize("field", NUMERIC_FIELDS, ids=[f"{k}:{_dotted(p)}" for k, p in NUMERIC_FIELDS])
def test_every_numeric_field_refuses_bad_values(
    tmp_path: Path, field: tuple[str, tuple[Any, ...]], bad: tuple[str, Any]
) -> None:
    kind, path = field
    name, value = bad
    data = yaml.safe_load(SHIPPED[kind][0].read_text())
    if name == "null" and any(k == kind and f"{_dotted(path)}.".startswith(f"{n}.") for k, n in NULLABLE):
        pytest.skip(f"{_dotted(path)}: null is documented (its default or the seed's value)")
    problems = _expect_field_error(tmp_path, kind, _set(data, path, value), path)
    assert any("(line " in p for p in problems), problems


def _all_mappings() -> list[tuple[str, tuple[Any, ...]]]:
    out = []
    for kind, (path, _) in SHIPPED.items():
        for m in _mappings(yaml.safe_load(path.read_text())):
            out.append((kind, m))
    return out


MAPPINGS = _all_mappings()


@pytest.mark.parametrize("where", MAPPINGS, ids=[f"{k}:{_dotted(p) or '(top)'}" for k, p in MAPPINGS])
def test_unknown_keys_are_refused_at_every_level(tmp_path: Path, where: tuple[str, tuple[Any, ...]]) -> None:
    kind, path = where
    data = yaml.safe_load(SHIPPED[kind][0].read_text())
    field = (*path, "no_such_key")
    problems = _expect_field_error(tmp_path, kind, _set(data, field, 1), field)
    # A model section says "Extra inputs"; a map keyed by arm side says which keys it takes.
    assert any("no_such_key" in p and ("Extra inputs" in p or "Input should be" in p) for p in problems), (
        problems
    )


# --- whole-file problems -----------------------------------------------------------------------------------


def _laughs(levels: int, width: int = 10) -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


FILE_CASES: list[tuple[str, bytes, str]] = [
    ("empty", b"", "file is empty"),
    ("only_comment", b"# nothing\n", "file is empty"),
    ("null_doc", b"~\n", "file is empty"),
    ("list_top", b"- 1\n- 2\n", "expected a mapping"),
    ("scalar_top", b"hello\n", "expected a mapping"),
    ("utf16", "takeoff_altitude_m: 1.0\n".encode("utf-16"), "not UTF-8"),
    ("latin1", "name: caf\xe9\n".encode("latin-1"), "not UTF-8"),
    ("nul_bytes", b"takeoff_altitude_m: 1.0\x00\n", "not valid YAML"),
    ("control_chars", b"takeoff_altitude_m: \x07\x08\n", "not valid YAML"),
    ("tab_indent", b"approach:\n\tyaw_deg: 1\n", "not valid YAML"),
    ("unclosed_list", b"takeoff_altitude_m: [1, 2\n", "not valid YAML"),
    ("unclosed_quote", b'takeoff_altitude_m: "1.0\n', "not valid YAML"),
    ("two_documents", b"a: 1\n---\nb: 2\n", "not valid YAML"),
    ("python_tag", b"takeoff_altitude_m: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
    ("unknown_tag", b"takeoff_altitude_m: !secret x\n", "not valid YAML"),
    ("undefined_alias", b"takeoff_altitude_m: *nothing\n", "not valid YAML"),
    ("unhashable_key", b"? [a, b]\n: 1\n", "not valid YAML"),
    (
        "duplicate_key",
        b"takeoff_altitude_m: 1.0\ntakeoff_altitude_m: 2.0\n",
        "duplicate key 'takeoff_altitude_m'",
    ),
    ("duplicate_nested", b"approach:\n  yaw_deg: 1\n  yaw_deg: 2\n", "duplicate key 'yaw_deg'"),
    ("recursive_alias", b"a: &a [*a]\n", "recursive alias"),
    ("recursive_map", b"a: &a {b: *a}\n", "recursive alias"),
    ("deep_lists", b"a: " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested deeper than"),
    ("deep_maps", b"a: " + b"{b: " * 200 + b"1" + b"}" * 200 + b"\n", "nested deeper than"),
    ("billion_laughs", _laughs(9).encode(), "aliases are expanded"),
    ("wide_laughs", _laughs(4, 1000).encode(), "aliases are expanded"),
    ("huge_int", b"takeoff_altitude_m: " + b"9" * 5000 + b"\n", "not a usable YAML value"),
    ("huge_file", b"# " + b"x" * 1_000_001 + b"\n", "larger than"),
    ("int_key", b"1: 2\n", "Keys should be strings"),
    ("null_key", b"~: 2\n", "Keys should be strings"),
    ("bad_merge", b"a: &a [1]\nb:\n  <<: *a\n", "not valid YAML"),
]


@pytest.mark.parametrize("case", FILE_CASES, ids=[c[0] for c in FILE_CASES])
@pytest.mark.parametrize("kind", ["mission", "scenario"])
def test_broken_files_get_one_clear_message(tmp_path: Path, kind: str, case: tuple[str, bytes, str]) -> None:
    _, raw, expected = case
    f = tmp_path / "bad.yaml"
    f.write_bytes(raw)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load_model(f, SHIPPED[kind][1])
    assert time.perf_counter() - t0 < 5.0, "a bomb must be refused quickly, not expanded"
    problems = info.value.problems
    assert all(p.startswith(f"{f}: ") for p in problems), problems
    assert any(expected in p for p in problems), problems


def test_the_bounds_leave_room_for_real_files() -> None:
    # Anchors of reasonable size still load (the campaign files use them), at the documented limits.
    ok = (
        "a: &a ["
        + ", ".join(["1"] * 100)
        + "]\nb: [*a, *a, *a]\n"
        + "c: "
        + "[" * (MAX_DEPTH - 1)
        + "]" * (MAX_DEPTH - 1)
    )
    assert parse_value(ok, "x")["b"][2][99] == 1
    with pytest.raises(ConfigError, match="nested deeper"):
        parse_value("c: " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "x")
    big = (
        "a: &a ["
        + ", ".join(["1"] * 1000)
        + "]\nb: ["
        + ", ".join(["*a"] * (MAX_EXPANDED_NODES // 1000 + 5))
        + "]"
    )
    with pytest.raises(ConfigError, match="aliases are expanded"):
        parse_value(big, "x")


def test_merge_keys_still_work_and_are_not_duplicates() -> None:
    data = parse_value("base: &b {x: 1, y: 2}\nthing:\n  <<: *b\n  y: 3\n", "x")
    assert data["thing"] == {"x": 1, "y": 3}


# --- random documents ---------------------------------------------------------------------------------------

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
KEYS = st.sampled_from(
    ["takeoff_altitude_m", "approach", "probe_start_ned_m", "roof", "incline_deg", "noise", "x", "faults"]
)
DOCS = st.recursive(
    SCALARS,
    lambda kids: st.one_of(st.lists(kids, max_size=4), st.dictionaries(KEYS, kids, max_size=4)),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    doc=st.dictionaries(KEYS, DOCS, max_size=5),
    model=st.sampled_from([MissionConfig, Scenario, VehicleConfig]),
)
def test_random_documents_load_or_give_config_errors(
    tmp_path: Path, doc: dict[str, Any], model: type
) -> None:
    f = tmp_path / "random.yaml"
    f.write_text(yaml.safe_dump(doc, allow_unicode=True))
    try:
        load_model(f, model)
    except ConfigError as exc:
        assert exc.problems and all(p.startswith(f"{f}: ") for p in exc.problems)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(raw=st.binary(max_size=400))
def test_random_bytes_load_or_give_config_errors(tmp_path: Path, raw: bytes) -> None:
    f = tmp_path / "random.yaml"
    f.write_bytes(raw)
    try:
        load_model(f, MissionConfig)
    except ConfigError as exc:
        assert exc.problems and all(p.startswith(f"{f}: ") for p in exc.problems)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_shipped_files_load_or_give_config_errors(tmp_path: Path, data: st.DataObject) -> None:
    # The real mission file with random bytes overwritten: a corrupted SD card, a bad merge.
    raw = bytearray((CONFIG_DIR / "mission.yaml").read_bytes())
    for _ in range(data.draw(st.integers(1, 8))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    f = tmp_path / "mission.yaml"
    f.write_bytes(bytes(raw))
    try:
        load_model(f, MissionConfig)
    except ConfigError as exc:
        assert exc.problems and all(p.startswith(f"{f}: ") for p in exc.problems)
