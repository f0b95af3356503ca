"""Fault injection: the scenario's `faults:` section, the mission's protections, and one SITL run per fault.

Fast unit tests first (models, the fault models, the mission's health checks); then the reduced fault set
(one seed per fault kind, <= 10 runs), slow + sitl, each asserting outcome == expected from
sim/scenarios/faults.yaml (docs/reliability.md has the table and the measured numbers).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import jsonschema
import pytest
from pydantic import ValidationError

from uamflight.config import MissionConfig
from uamflight.config.loader import read_yaml
from uamflight.errors import MissionAborted
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.ports import FAULT_LOST, ArmsSample, JointState
from uamflight_sim.inprocess.bus_faults import BusFaults, battery
from uamflight_sim.plant.faults import world_scenario
from uamflight_sim.scenario import BatteryFaults, FaultsConfig, Scenario, ServoBusFaults

FAULTS_YAML = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "faults.yaml"
SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "sim-summary.schema.json").read_text())
IDS = (11, 32, 13, 1, 2, 3)


# --- the faults section ----------------------------------------------------------------------------------


def test_faults_are_off_by_default_and_bounded() -> None:
    assert not Scenario().faults.any
    assert Scenario().faults == FaultsConfig()
    bad: dict[str, Any]
    for bad in (
        {"servo_bus": {"timeout_rate": 1.5}},
        {"servo_bus": {"dead_servo_id": 254}},
        {"gyro": {"spike_rad_s": float("nan")}},
        {"gyro": {"bias_jump_rad_s": [5.0, 0, 0]}},
        {"gusts": [{"at_s": 1, "force_ned_n": [1e3, 0, 0], "duration_s": 1}]},
        {"false_contact": {"torque_body_nm": [1, 0, 0]}},  # needs a time
        {"false_contact": {"at_s": 3, "after_first_contact_s": 2}},  # not both
        {"roof": {"offset_ned_m": [200, 0, 0]}},
        {"battery": {"drain_per_s": -0.1}},
        {"no_such_fault": {}},
    ):
        with pytest.raises(ValidationError):
            Scenario.model_validate({"faults": bad})


def test_roof_faults_move_only_the_worlds_roof() -> None:
    sc = Scenario.model_validate({"faults": {"roof": {"offset_ned_m": [0.0, 0.5, 0.0]}}})
    w = world_scenario(sc)
    assert w.roof.center_ned_m == (2.0, 0.5, -0.8) and sc.roof.center_ned_m == (2.0, 0.0, -0.8)
    assert not world_scenario(Scenario.model_validate({"faults": {"roof": {"missing": True}}})).roof.present
    assert world_scenario(Scenario()) is not None and world_scenario(Scenario()).roof == Scenario().roof


def test_battery_ramp() -> None:
    cfg = BatteryFaults(drain_start_s=10.0, drain_per_s=0.01)
    assert battery(cfg, 5.0) == (25.2, 1.0)
    v, r = battery(cfg, 90.0)
    assert r == pytest.approx(0.2) and v == pytest.approx(19.8 + 5.4 * 0.2)
    assert battery(cfg, 1e4)[1] == 0.0
    assert battery(BatteryFaults(), 1e4) == (25.2, 1.0)


def test_bus_faults_retries_absorb_rare_failures_and_latch_frequent_ones() -> None:
    rare = BusFaults(ServoBusFaults(timeout_rate=0.01, corrupt_rate=0.01), IDS, seed=1)
    lost = [rare.cycle(k * 0.01) for k in range(20_000)]
    assert sum(x is not None for x in lost) <= 2  # P(cycle fails) = 0.02^3 = 8e-6
    assert rare.retries > 200 and rare.timeouts > 100 and rare.checksum_errors > 100
    often = BusFaults(ServoBusFaults(timeout_rate=0.5), IDS, seed=1)
    fates = [often.cycle(0.0) for _ in range(200)]
    assert any(f is not None and f[0] == "timeout" and f[1] in IDS for f in fates)
    dead = BusFaults(ServoBusFaults(dead_servo_id=13, dead_at_s=5.0), IDS, seed=1)
    assert dead.cycle(4.99) is None and dead.cycle(5.0) == ("timeout", 13)


# --- the mission's health checks (a VehicleIO with stand-ins for the ports) ---------------------------------


def _io(remaining: float, flags: tuple[int, int, int] = (0, 0, 0), low: float = 0.2) -> VehicleIO:
    state = SimpleNamespace(battery_remaining=remaining, battery_v=21.0)
    js = JointState("right", 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), fault_flags=flags)
    arms = ArmsSample(0.0, js, JointState("left", 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    cfg = MissionConfig.model_validate({"battery": {"min_remaining": low}})
    return VehicleIO(
        flight=SimpleNamespace(state=lambda: state),
        clock=None,  # type: ignore[arg-type]
        guidance=None,  # type: ignore[arg-type]
        battery=cfg.battery,
        arms_sample=lambda: arms,
    )


@pytest.mark.parametrize("remaining", [1.0, 0.21, 0.2, math.nan, -1.0])
def test_battery_above_the_threshold_or_unknown_keeps_flying(remaining: float) -> None:
    _io(remaining).check_health()


@pytest.mark.parametrize("remaining", [0.19, 0.05, 0.0])
def test_low_battery_aborts_to_fly_home(remaining: float) -> None:
    with pytest.raises(MissionAborted) as info:
        _io(remaining).check_health()
    assert info.value.reason == "low_battery"


def test_battery_check_can_be_switched_off() -> None:
    _io(0.0, low=0.0).check_health()


def test_a_lost_servo_aborts_into_the_failsafe() -> None:
    with pytest.raises(MissionAborted) as info:
        _io(1.0, flags=(0, 0, FAULT_LOST)).check_health()
    assert info.value.reason == "servo_lost" and "right q3" in str(info.value)
    _io(1.0, flags=(0x20, 0, 0)).check_health()  # an overload bit alone is not a lost servo


def test_the_fault_campaign_file_is_a_campaign_plus_expectations() -> None:
    from uamflight_sim.campaign.spec import Campaign, expand

    data, _ = read_yaml(FAULTS_YAML)
    expects = {s["name"]: s.pop("expect") for s in data["sets"]}
    specs = expand(Campaign.model_validate(data), FAULTS_YAML.parent)
    assert len(specs) >= 200
    assert all(e["outcome"] in ("landed", "aborted") and e["on_ground"] is True for e in expects.values())
    assert {s.set_name for s in specs} == set(expects)
    assert all(s.scenario.faults.any for s in specs)


# --- one SITL run per fault kind ---------------------------------------------------------------------------


def _reduced_set() -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """The first run of each set of faults.yaml (its seed, its draws), without the duplicate kinds."""
    from uamflight_sim.campaign.spec import Campaign, expand

    data, _ = read_yaml(FAULTS_YAML)
    expects = {s["name"]: s.pop("expect") for s in data["sets"]}
    keep = [
        "servo-bus-low",
        "servo-bus-high",
        "dead-servo",
        "gyro-spikes-big",  # the strong set (10 rad/s at 5 Hz): the rate-step filter's case
        "gyro-bias-jump",
        "gyro-silent",  # the servo channels alone (issue #18: a gyro fault)
        "gust",
        "false-contact-active",
        "roof-missing",
        "roof-offset-east",
        "low-battery",
    ]
    firsts = {}
    for spec in expand(Campaign.model_validate(data), FAULTS_YAML.parent, seeds=1):
        firsts[spec.set_name] = spec.scenario.model_dump(mode="json")
    return [(name, firsts[name], expects[name]) for name in keep]


REDUCED = _reduced_set()
FAULT_RUN_MAX_ABS_INCLINE_ERROR_DEG = 0.5  # the README incline target; the test argues the margin
# Expected outcomes this product does not meet yet (docs/reliability.md, "open"): strict xfail, so a fix
# turns them into failures that ask for the mark to go. (false-contact-active: fixed by the contact
# confirmation; gyro-spikes-big: by the rate-step filter.)
OPEN: dict[str, str] = {}


@pytest.mark.slow
@pytest.mark.sitl
@pytest.mark.parametrize("name,scenario,expect", REDUCED, ids=[r[0] for r in REDUCED])
def test_fault_outcome_is_the_expected_one(
    name: str, scenario: dict[str, Any], expect: dict[str, Any], request: pytest.FixtureRequest
) -> None:
    if name in OPEN:
        request.applymarker(pytest.mark.xfail(reason=OPEN[name], strict=True))
    from uamflight_sim.inprocess.run import run_sim

    s = run_sim(scenario=Scenario.model_validate(scenario), max_wall_s=300.0).summary
    what = f"{s['outcome']} {s['reason']}: {s['message']}"
    assert s["disarmed"] and s["outcome"] != "failed", what  # always down, with a reason
    assert s["outcome"] == expect["outcome"], what
    assert s["reason"] == expect["reason"], what
    if "max_abs_incline_error_deg" in expect and s["outcome"] == "landed":
        assert abs(s["incline_error_deg"]) <= expect["max_abs_incline_error_deg"], what
        # faults.yaml's 3.0 deg is the campaign's pass line (a wrong-plane landing is ~17 deg off). The
        # README claims <= 0.5 deg, and the 144 landings of the full fault campaign measured max 0.36 deg;
        # each run here is the first seed of its set, so it is one of those 144 and deterministic: the
        # project's 0.5 deg target leaves 0.14 deg over the worst landing measured under any fault.
        assert abs(s["incline_error_deg"]) <= FAULT_RUN_MAX_ABS_INCLINE_ERROR_DEG, what
    jsonschema.validate(s, SCHEMA)  # the README: the summary follows docs/sim-summary.schema.json
