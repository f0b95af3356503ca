"""Campaign file validation and expansion into runs (fast: no simulation)."""

from __future__ import annotations

from pathlib import Path

import pytest

from uamflight.cli import main
from uamflight.errors import ConfigError
from uamflight_sim.campaign.spec import Campaign, expand, load_and_expand

REPO = Path(__file__).parents[2]


def _campaign(**set_fields: object) -> Campaign:
    return Campaign.model_validate({"name": "t", "seed": 7, "sets": [{"name": "a", **set_fields}]})


def test_paper_campaign_is_the_papers_protocol() -> None:
    _, specs = load_and_expand(REPO / "sim" / "scenarios" / "paper.yaml")
    assert [s.run_id for s in specs][:3] == ["11.3-000", "11.3-001", "11.3-002"]
    assert sorted({s.scenario.roof.incline_deg for s in specs}) == [11.3, 20.6, 30.5]
    assert len(specs) == 9
    for s in specs:
        assert 0.95 <= s.scenario.mismatch.thrust_scale <= 1.05
        assert 0.90 <= s.scenario.mismatch.inertia_scale <= 1.10
        assert s.scenario.noise.mocap_position_m == 0.001
    assert len({s.scenario.seed for s in specs}) == 9
    assert len({s.scenario.mismatch.thrust_scale for s in specs}) == 9  # every run its own mismatch


def test_randomized_campaign_covers_the_envelope() -> None:
    _, specs = load_and_expand(REPO / "sim" / "scenarios" / "randomized.yaml")
    assert len(specs) >= 60
    inc = [s.scenario.roof.incline_deg for s in specs]
    hdg = [s.scenario.roof.heading_deg for s in specs]
    assert 0.0 <= min(inc) < 5.0 and 30.0 < max(inc) <= 35.0
    assert min(hdg) < 45.0 and max(hdg) > 315.0
    assert all(s.mode_3d == "on" and s.scenario.probe_start_ned_m is not None for s in specs)
    gusts = [s.scenario.faults.gusts for s in specs]
    assert all(len(g) == 2 and 30.0 <= g[0].at_s <= g[1].at_s <= 110.0 for g in gusts)
    assert len({g[0].force_ned_n for g in gusts}) == len(specs)  # drawn per run


def test_expansion_is_reproducible_and_prefix_stable() -> None:
    c = _campaign(runs=4, random={"mismatch.thrust_scale": {"uniform": [0.9, 1.1]}})
    a, b = expand(c), expand(c)
    assert [s.digest for s in a] == [s.digest for s in b]
    more = expand(c, seeds=6)  # --seeds 6: the first 4 runs are the same runs (resume stays valid)
    assert [s.digest for s in more[:4]] == [s.digest for s in a]
    assert len({s.digest for s in more}) == 6


def test_variations_times_runs_and_overrides() -> None:
    c = _campaign(
        base={"roof": {"incline_deg": 5.0}},
        runs=2,
        seed=100,
        set={"noise.mocap_position_m": 0.002, "start.position_ned_m.1": 0.5},
        variations=[{"roof.incline_deg": 10.0}, {"roof.incline_deg": 15.0, "roof.heading_deg": 0.0}],
        mode_3d="off",
    )
    specs = expand(c)
    assert [s.run_id for s in specs] == ["a-000", "a-001", "a-002", "a-003"]
    assert [s.scenario.roof.incline_deg for s in specs] == [10.0, 10.0, 15.0, 15.0]
    assert [s.scenario.seed for s in specs] == [100, 101, 102, 103]
    assert specs[3].scenario.roof.heading_deg == 0.0 and specs[0].scenario.roof.heading_deg == 90.0
    assert all(s.scenario.noise.mocap_position_m == 0.002 for s in specs)
    assert specs[0].scenario.start.position_ned_m == (0.0, 0.5)
    assert specs[0].scenario.name == "a-000" and specs[0].mode_3d == "off"


def test_probe_offset_is_relative_to_the_default_start() -> None:
    c = _campaign(
        base={"roof": {"center_ned_m": [3.0, 1.0, -0.5]}}, set={"probe_offset_ned_m": [0.1, -0.2, 0.05]}
    )
    (s,) = expand(c)
    assert s.scenario.probe_start_ned_m == pytest.approx((3.1, 0.8, -0.5 - 0.8 + 0.05))


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"runs": 0}, "runs"),
        ({"bogus": 1}, "bogus"),
        ({"set": {"mismatch.thrust_scale": 3.0}}, "thrust_scale"),
        ({"set": {"roof.nope": 1.0}}, "nope"),
        ({"set": {"Roof Incline": 1.0}}, "dotted"),
        ({"set": {"seed": 3}}, "seed"),
        ({"random": {"roof.incline_deg": {"uniform": [10.0, 1.0]}}}, "low"),
        ({"random": {"roof.incline_deg": {"uniform": [1.0, 2.0], "normal": [0.0, 1.0]}}}, "exactly one"),
        ({"base": "no-such-scenario"}, "no such file"),
        ({"set": {"probe_offset_ned_m.3": 0.1}}, "axis"),
        ({"random": {"roof.incline_deg": {"uniform": [0.0, 80.0]}}}, "80.0 is not a valid value"),
        ({"random": {"mismatch.thrust_scale": {"choice": [1.0, 9.0]}}}, "9.0 is not a valid value"),
        ({"mission": {"landing.no_such_key": 1.0}}, "landing.no_such_key' is not in the config"),
        ({"mission": {"landing.max_incline_ci95_deg": -1.0}}, "max_incline_ci95_deg"),
        ({"mission": {"Landing Max": 1.0}}, "dotted key"),
        ({"companion": [{"kind": "loop_stall", "duration_s": 0.3}]}, "need path: wire"),
        ({"path": "wire", "companion": [{"kind": "fire"}]}, "fire"),
        ({"path": "wire", "companion": [{"kind": "loop_stall", "duration_s": 30.0}]}, "duration_s"),
        ({"path": "wire", "companion": [{"kind": "mavlink_loss", "rate": 0.9}]}, "rate"),
        ({"path": "wire", "companion": [{"kind": "servo_unplug", "duration_s": 1, "phase": "x"}]}, "phase"),
        ({"path": "wire", "companion": [{"kind": "log_full"}]}, "when"),
        ({"path": "carrier-pigeon"}, "path"),
    ],
)
def test_bad_campaigns_are_clear_errors(fields: dict[str, object], needle: str, tmp_path: Path) -> None:
    import yaml

    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"name": "t", "sets": [{"name": "a", **fields}]}))
    with pytest.raises(ConfigError) as exc:
        load_and_expand(f)
    assert needle in str(exc.value)


def test_a_sets_mission_overrides_reach_its_runs_and_their_identity() -> None:
    from uamflight.config import CONFIG_DIR, load_mission
    from uamflight_sim.inprocess.sitl import override_mission

    plain = expand(_campaign(runs=1))
    (changed,) = expand(
        _campaign(runs=1, mission={"landing.max_incline_ci95_deg": None, "probing.max_contacts": 4})
    )
    assert changed.mission == {"landing.max_incline_ci95_deg": None, "probing.max_contacts": 4}
    assert changed.params()["mission"] == changed.mission and plain[0].mission == {}
    # The same scenario with another method is another run: resume must not mix them.
    assert changed.scenario == plain[0].scenario and changed.digest != plain[0].digest
    cfg = override_mission(load_mission(CONFIG_DIR / "mission.yaml"), changed.mission)
    assert cfg.landing.max_incline_ci95_deg is None and cfg.probing.max_contacts == 4
    assert override_mission(cfg, {}) is cfg
    # A section as a mapping changes what it names and keeps the rest (it replaced the section once: every
    # other key fell back to its pydantic default, refine_to_ci95_deg to None among them).
    base = load_mission(CONFIG_DIR / "mission.yaml")
    nested = override_mission(
        base, {"probing": {"speed_m_s": 0.15, "start_body_m": {"left": [0.0, -0.41, 0.25]}}}
    )
    assert (
        nested.probing.speed_m_s == 0.15
        and nested.probing.refine_to_ci95_deg == base.probing.refine_to_ci95_deg
    )
    assert nested.probing.start_body_m["left"] == (0.0, -0.41, 0.25)
    assert nested.probing.start_body_m["right"] == base.probing.start_body_m["right"]
    with pytest.raises(ValueError, match=r"probing\.speed_ms"):
        override_mission(base, {"probing": {"speed_ms": 0.15}})


def test_duplicate_set_names_are_refused() -> None:
    with pytest.raises(ValueError, match="unique"):
        Campaign.model_validate({"sets": [{"name": "a"}, {"name": "a"}]})


def test_cli_bad_file_exits_2_without_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("name: t\nsets:\n  - name: a\n    runs: -1\n")
    assert main(["campaign", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "runs" in err and "line 4" in err and "Traceback" not in err
    assert main(["campaign", str(tmp_path / "missing.yaml")]) == 2
    assert main(["campaign", str(f), "--jobs", "0"]) == 2
    assert not (tmp_path / "o").exists()


def test_the_companion_fault_campaign_is_wire_runs_with_one_fault_each() -> None:
    _, specs = load_and_expand(REPO / "sim" / "scenarios" / "faults-companion.yaml")
    assert len(specs) == 12 and all(s.path == "wire" and len(s.companion) == 1 for s in specs)
    kinds = {s.companion[0].kind for s in specs}
    assert kinds == {
        "loop_stall",
        "cpu_hog",
        "log_full",
        "mavlink_loss",
        "mavlink_outage",
        "servo_unplug",
        "autopilot_reboot",
        "command_flood",
    }
    assert all(s.expect is not None for s in specs)  # every case has its ending written down
    cut = {s.set_name for s in specs if s.expect is not None and s.expect.log == "cut"}
    assert cut == {"log-full-before", "log-full-during"}


def test_the_path_and_the_faults_are_part_of_a_runs_identity() -> None:
    (plain,) = expand(_campaign(runs=1))
    (wire,) = expand(_campaign(runs=1, path="wire"))
    (stall,) = expand(_campaign(runs=1, path="wire", companion=[{"kind": "loop_stall", "duration_s": 0.3}]))
    (longer,) = expand(_campaign(runs=1, path="wire", companion=[{"kind": "loop_stall", "duration_s": 1.0}]))
    assert len({plain.digest, wire.digest, stall.digest, longer.digest}) == 4
    assert plain.scenario == stall.scenario
    assert stall.params()["companion"] == [
        {"kind": "loop_stall", "phase": "probe", "after_s": 5.0, "duration_s": 0.3}
    ]
    # An in-process run's digest is what it was before the wire path existed: old results stay valid.
    import hashlib
    import json

    blob = json.dumps([plain.scenario.model_dump(mode="json"), plain.mode_3d], sort_keys=True)
    assert plain.digest == hashlib.sha256(blob.encode()).hexdigest()[:16]


def test_cli_sets_picks_sets_and_names_a_wrong_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = REPO / "sim" / "scenarios" / "faults-companion.yaml"
    assert main(["campaign", str(f), "--sets", "loop-stall-1s,nope", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no set nope" in err and "servo-unplug" in err and "Traceback" not in err
    assert main(["campaign", str(f), "--sets", ",", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_wire_runs_are_refused_on_a_cluster(tmp_path: Path) -> None:
    from uamflight_sim.campaign import runner

    specs = expand(_campaign(runs=1, path="wire"))
    with pytest.raises(ConfigError, match="run them locally"):
        runner.execute(runner.plan(specs, tmp_path, False), tmp_path, jobs=1, scheduler="tcp://127.0.0.1:1")
