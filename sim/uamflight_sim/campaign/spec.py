"""The campaign file (YAML) and its expansion into independent runs, each a full `Scenario`.

A set is a base scenario, fixed overrides, optional variations and random distributions; it expands into
`len(variations) x runs` runs. Every random draw comes from a generator seeded by (campaign seed, set name,
run index), so a run's scenario depends on nothing but the file and its index: re-expanding (resume, more
seeds) gives the same scenario for the same run id.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Self

import numpy as np
from pydantic import Field, ValidationError, model_validator

from uamflight.config.base import Strict
from uamflight.config.loader import format_validation, load_model, read_yaml
from uamflight.config.mission import DEFAULT_ABOVE_ROOF_M
from uamflight.errors import ConfigError
from uamflight_sim.scenario import SCENARIO_DIR, Scenario, load_scenario
from uamflight_sim.wire.companion import CompanionFault

MAX_RUNS = 10_000
SET_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,39}$"  # becomes a directory name and part of run ids
KEY_PATTERN = r"^[a-z_0-9]+(\.[a-z_0-9]+)*$"
# Virtual key: an offset of the probing start from its default (above the roof centre) [m], per NED axis.
PROBE_OFFSET_KEY = "probe_offset_ned_m"
Mode3D = Literal["auto", "on", "off"]
# inprocess: the lockstep sim, faster than real time; wire: `uamflight sim --wire`, the drone's code path
# (MAVSDK, the serial driver) against the world in real time, one run at a time.
SimPath = Literal["inprocess", "wire"]
Value = float | int | bool | str


class Dist(Strict):
    """One random distribution; exactly one of the fields."""

    uniform: tuple[float, float] | None = Field(default=None, description="low, high (inclusive)")
    normal: tuple[float, float] | None = Field(default=None, description="mean, std")
    choice: list[Value] | None = Field(default=None, min_length=1, max_length=1000)

    @model_validator(mode="after")
    def _one(self) -> Self:
        given = [n for n in ("uniform", "normal", "choice") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of uniform: [low, high], normal: [mean, std], choice: [...]")
        if self.uniform is not None and not self.uniform[0] <= self.uniform[1]:
            raise ValueError("uniform: low must not exceed high")
        if self.normal is not None and self.normal[1] < 0.0:
            raise ValueError("normal: std must be >= 0")
        return self

    def draw(self, rng: np.random.Generator) -> Value:
        if self.uniform is not None:
            return float(rng.uniform(*self.uniform))
        if self.normal is not None:
            return float(rng.normal(*self.normal))
        assert self.choice is not None
        return self.choice[int(rng.integers(len(self.choice)))]


Overrides = dict[str, Value | list[Value]]
MissionOverrides = dict[str, Value | list[Value] | None]  # null: e.g. landing.max_incline_ci95_deg off
# What the mission does about a fault (docs/reliability.md): documentation only, never compared with a run.
Action = Literal["continue", "retry", "re-probe", "hold", "abort-and-land", "abort-and-fly-home"]


class Expect(Strict):
    """A set's expected ending, checked against every run's summary (`uamflight_sim.campaign.expect`)."""

    outcome: Literal["landed", "aborted"] = Field(description="summary outcome; 'failed' is never expected")
    reason: str = Field(
        default="", pattern=r"^[a-z0-9_]{0,64}$", description="summary reason, e.g. servo_lost ('' landed)"
    )
    on_ground: bool = Field(default=True, description="the run ends disarmed (summary 'disarmed')")
    max_abs_incline_error_deg: float | None = Field(
        default=None, gt=0.0, le=90.0, description="landed runs: bound on |incline_error_deg| [deg]"
    )
    action: Action = Field(description="what the mission is meant to do (documentation)")
    log: Literal["complete", "cut"] = Field(
        default="complete",
        description="the flight log: whole, or cut by a full disk (the summary's flight_log names the error)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if self.outcome == "landed" and self.reason:
            raise ValueError('a landed run has no reason: give reason: "" with outcome: landed')
        if self.outcome == "aborted" and not self.reason:
            raise ValueError("outcome: aborted needs the reason the summary gives (e.g. servo_lost)")
        if self.max_abs_incline_error_deg is not None and self.outcome != "landed":
            raise ValueError("max_abs_incline_error_deg applies to outcome: landed only")
        return self


class RunSet(Strict):
    name: str = Field(pattern=SET_NAME_PATTERN, description="set name (table row, run id prefix)")
    description: str = Field(default="", max_length=500)
    base: str | dict[str, Any] = Field(
        default="paper-20.6", description="scenario file, a name in sim/scenarios/, or inline Scenario fields"
    )
    mode_3d: Mode3D | None = Field(default=None, description="third contact: auto/on/off (None: config)")
    runs: int = Field(default=1, ge=1, le=1000, description="runs (seeds) per variation")
    seed: int | None = Field(default=None, ge=0, le=2**32 - 1001, description="first run's noise seed")
    set: Overrides = Field(default_factory=dict, description="fixed overrides, dotted keys")
    variations: list[Overrides] = Field(default_factory=list, max_length=1000)
    random: dict[str, Dist] = Field(default_factory=dict, description="dotted key -> distribution")
    mission: MissionOverrides = Field(
        default_factory=dict,
        description="mission config overrides for this set, dotted keys (the method under test)",
    )
    expect: Expect | None = Field(default=None, description="expected ending of every run (fault sets)")
    path: SimPath = Field(default="inprocess", description="in-process sim, or the wire path (real time)")
    companion: list[CompanionFault] = Field(
        default_factory=list, max_length=8, description="faults of the app's own computer (path: wire)"
    )

    @model_validator(mode="after")
    def _keys(self) -> Self:
        if self.companion and self.path != "wire":
            raise ValueError("companion faults hit the app's own computer: they need path: wire")
        keys = [*self.set, *self.random, *(k for v in self.variations for k in v)]
        for k in keys:
            if not re.match(KEY_PATTERN, k):
                raise ValueError(f"'{k}' is not a dotted scenario key like mismatch.thrust_scale")
        if "seed" in keys or "name" in keys:
            raise ValueError("seed and name are set by the campaign (use the set's seed:)")
        return self


class Campaign(Strict):
    name: str = Field(default="campaign", pattern=SET_NAME_PATTERN)
    description: str = Field(default="", max_length=2000)
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description="seeds every random draw")
    sets: list[RunSet] = Field(min_length=1, max_length=100)

    @model_validator(mode="after")
    def _unique(self) -> Self:
        names = [s.name for s in self.sets]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"set names must be unique: {', '.join(dup)}")
        total = sum(s.runs * max(1, len(s.variations)) for s in self.sets)
        if total > MAX_RUNS:
            raise ValueError(f"the campaign expands into {total} runs, more than {MAX_RUNS}")
        return self


@dataclass(frozen=True)
class RunSpec:
    """One independent run: everything a worker needs, and the key parameters for the results."""

    run_id: str
    set_name: str
    index: int  # within the set
    variation: int | None
    scenario: Scenario
    mode_3d: Mode3D | None
    overrides: dict[str, Any] = field(default_factory=dict)
    expect: Expect | None = None  # not part of the digest: what a run flies does not depend on it
    mission: dict[str, Any] = field(default_factory=dict)  # the set's mission config overrides
    path: SimPath = "inprocess"
    companion: tuple[CompanionFault, ...] = ()

    @property
    def digest(self) -> str:
        """Identity of what the run flies: resume trusts a finished run only if this matches."""
        what: list[Any] = [self.scenario.model_dump(mode="json"), self.mode_3d]
        if self.mission:  # (absent from older runs' digests: they stay valid)
            what.append(self.mission)
        if self.path != "inprocess":
            what.append({"path": self.path, "companion": [f.model_dump(mode="json") for f in self.companion]})
        blob = json.dumps(what, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def params(self) -> dict[str, Any]:
        sc = self.scenario
        return {
            "incline_deg": sc.roof.incline_deg,
            "roof_heading_deg": sc.roof.heading_deg,
            "roof_present": sc.roof.present,
            "mode_3d": self.mode_3d,
            "seed": sc.seed,
            "thrust_scale": sc.mismatch.thrust_scale,
            "inertia_scale": sc.mismatch.inertia_scale,
            "mocap_noise_m": sc.noise.mocap_position_m,
            "probe_start_ned_m": None if sc.probe_start_ned_m is None else list(sc.probe_start_ned_m),
            "overrides": self.overrides,
            "mission": self.mission,
            "path": self.path,
            "companion": [f.model_dump(mode="json") for f in self.companion],
        }


def load_campaign(path: str | Path) -> Campaign:
    return load_model(path, Campaign)


def _resolve_base(base: str | dict[str, Any], campaign_dir: Path) -> dict[str, Any]:
    if isinstance(base, dict):
        # Filled with the defaults, so dotted overrides find every sub-key; bad inline fields fail here.
        try:
            return Scenario.model_validate(base).model_dump(mode="json")
        except ValidationError as exc:
            raise ConfigError(format_validation("base", exc, {})) from exc
    p = Path(base)
    for cand in (p if p.is_absolute() else campaign_dir / p, SCENARIO_DIR / p, SCENARIO_DIR / f"{base}.yaml"):
        if cand.is_file():
            return load_scenario(cand).model_dump(mode="json")
    raise ConfigError([f"base scenario '{base}': no such file (next to the campaign or in {SCENARIO_DIR})"])


def _set_key(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node: Any = d
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ValueError(f"'{key}': index {part} is out of range")
            idx: Any = int(part)
        elif isinstance(node, dict):
            idx = part
            if not last and node.get(part) is None:
                raise ValueError(f"'{key}': '{part}' has no sub-keys")
        else:  # a scalar where the key goes deeper: a user's typo, reported like the others
            raise ValueError(f"'{key}': '{parts[i - 1]}' has no sub-keys")  # noqa: TRY004
        if last:
            node[idx] = value
        else:
            node = node[idx]
            if isinstance(node, tuple):
                raise ValueError(f"'{key}': cannot index into a tuple")


def _default_probe_start(sc: dict[str, Any]) -> list[float]:
    if sc.get("probe_start_ned_m") is not None:
        return list(sc["probe_start_ned_m"])
    cx, cy, cz = Scenario.model_validate(sc).roof.center_ned_m
    return [cx, cy, cz - DEFAULT_ABOVE_ROOF_M]


def _apply(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    sc = copy.deepcopy(base)
    offset = [0.0, 0.0, 0.0]
    for key, value in overrides.items():
        if key == PROBE_OFFSET_KEY or key.startswith(PROBE_OFFSET_KEY + "."):
            if key == PROBE_OFFSET_KEY:
                if not (isinstance(value, list) and len(value) == 3):
                    raise ValueError(f"'{key}' must be a list of 3 numbers [m]")
                offset = [float(v) for v in value]
            else:
                axis = key.removeprefix(PROBE_OFFSET_KEY + ".")
                if axis not in ("0", "1", "2"):
                    raise ValueError(f"'{key}': axis must be 0, 1 or 2 (north, east, down)")
                offset[int(axis)] = float(value)
            continue
        _set_key(sc, key, list(value) if isinstance(value, list) else value)
    if any(offset):
        sc["probe_start_ned_m"] = [a + b for a, b in zip(_default_probe_start(sc), offset, strict=True)]
    return sc


def _check_ranges(rs: RunSet, base: dict[str, Any]) -> list[str]:
    """Every end of a uniform range and every choice must be a valid scenario, not only the values drawn."""
    out = []
    for key, dist in rs.random.items():
        if dist.uniform is not None:
            ends: list[Value] = list(dist.uniform)
        else:
            ends = list(dist.choice or [])
        for v in ends:
            try:
                Scenario.model_validate(_apply(base, {**rs.set, key: v}))
            except (ValidationError, ValueError) as exc:
                msg = (
                    exc.errors(include_url=False)[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
                )
                out.append(f"set '{rs.name}': random.{key}: {v!r} is not a valid value: {msg}")
                break
    return out


def _check_mission(rs: RunSet) -> list[str]:
    """The set's mission overrides must make a valid mission config (of config/mission.yaml)."""
    if not rs.mission:
        return []
    from uamflight.config import CONFIG_DIR, load_mission
    from uamflight_sim.inprocess.sitl import override_mission

    bad = [k for k in rs.mission if not re.match(KEY_PATTERN, k)]
    if bad:
        return [
            f"set '{rs.name}': mission.{k} is not a dotted key like landing.max_incline_ci95_deg" for k in bad
        ]
    try:
        override_mission(load_mission(CONFIG_DIR / "mission.yaml"), rs.mission)
    except ValidationError as exc:
        return format_validation(f"set '{rs.name}': mission", exc, {})
    except ValueError as exc:
        return [f"set '{rs.name}': {exc}"]
    return []


def _first_seed(campaign: Campaign, rs: RunSet) -> int:
    if rs.seed is not None:
        return rs.seed
    return zlib.crc32(f"{campaign.seed}/{rs.name}".encode()) % 2**31


def expand(campaign: Campaign, campaign_dir: Path = Path(), seeds: int | None = None) -> list[RunSpec]:
    """Every run of the campaign, in file order; raise `ConfigError` listing every bad set."""
    specs: list[RunSpec] = []
    problems: list[str] = []
    for rs in campaign.sets:
        runs = rs.runs if seeds is None else seeds
        try:
            base = _resolve_base(rs.base, campaign_dir)
        except ConfigError as exc:
            problems += [f"set '{rs.name}': {p}" for p in exc.problems]
            continue
        base.pop("seed", None)
        bad = _check_ranges(rs, base) + _check_mission(rs)
        if bad:
            problems += bad
            continue
        variations: list[Overrides | None] = list(rs.variations) or [None]
        for v, variation in enumerate(variations):
            for r in range(runs):
                k = v * runs + r
                rng = np.random.default_rng([campaign.seed, zlib.crc32(rs.name.encode()), k])
                drawn = {key: rs.random[key].draw(rng) for key in sorted(rs.random)}
                overrides: dict[str, Any] = {**rs.set, **(variation or {}), **drawn}
                run_id = f"{rs.name}-{k:03d}"
                try:
                    data = _apply(base, overrides)
                    data.update(name=run_id, seed=_first_seed(campaign, rs) + k)
                    sc = Scenario.model_validate(data)
                except ValidationError as exc:
                    problems += format_validation(f"set '{rs.name}' run {k}", exc, {})
                    break
                except ValueError as exc:
                    problems.append(f"set '{rs.name}' run {k}: {exc}")
                    break
                var = None if variation is None else v
                specs.append(
                    RunSpec(
                        run_id,
                        rs.name,
                        k,
                        var,
                        sc,
                        rs.mode_3d,
                        overrides,
                        rs.expect,
                        dict(rs.mission),
                        path=rs.path,
                        companion=tuple(rs.companion),
                    )
                )
            else:
                continue
            break  # one message per bad set is enough: the others would repeat it
    if problems:
        raise ConfigError(problems)
    return specs


def load_and_expand(path: str | Path, seeds: int | None = None) -> tuple[Campaign, list[RunSpec]]:
    p = Path(path)
    if not p.exists() and p.parent == Path() and (SCENARIO_DIR / f"{p.name}.yaml").exists():
        p = SCENARIO_DIR / f"{p.name}.yaml"
    read_yaml(p)  # a missing or unreadable file gets the loader's message before validation
    campaign = load_campaign(p)
    try:
        return campaign, expand(campaign, p.parent, seeds)
    except ConfigError as exc:
        raise ConfigError([f"{p}: {line}" for line in exc.problems]) from exc
