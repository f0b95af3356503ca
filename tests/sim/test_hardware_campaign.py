"""The hardware campaign files: the paper protocol on hardware.yaml's profile, and the randomized draws."""

from __future__ import annotations

from uamflight_sim.campaign.spec import load_and_expand
from uamflight_sim.scenario import load_scenario


def test_paper_hardware_is_the_paper_protocol_on_the_hardware_profile() -> None:
    _, hw_specs = load_and_expand("sim/scenarios/paper-hardware.yaml")
    _, paper_specs = load_and_expand("sim/scenarios/paper.yaml")
    typical = load_scenario("hardware").hardware
    assert len(hw_specs) == len(paper_specs) == 9
    for hw, paper in zip(hw_specs, paper_specs, strict=True):
        assert hw.scenario.hardware == typical
        # Everything else as the paper protocol: roof, seeds, the mismatch draws.
        assert hw.scenario.model_copy(update={"hardware": paper.scenario.hardware}) == paper.scenario
    assert sorted({s.scenario.roof.incline_deg for s in hw_specs}) == [11.3, 20.6, 30.5]


def test_randomized_hardware_draws_every_knob_within_its_range() -> None:
    _, specs = load_and_expand("sim/scenarios/randomized-hardware.yaml")
    assert len(specs) == 100
    hw = [s.scenario.hardware for s in specs]
    ranges = {
        "joint_zero_offset_deg_std": (0.3, 3.0),
        "servo_backlash_deg": (0.5, 2.0),
        "servo_compliance_deg_per_nm": (1.5, 2.5),
        "ext_stage_backlash_deg": (0.0, 2.0),
        "ext_stage_compliance_deg_per_nm": (0.1, 1.8),
        "link_flex_m_per_n": (1e-4, 3e-4),
        "joint_state_latency_s": (0.02, 0.06),
        "mocap_latency_s": (0.005, 0.05),
    }
    for key, (lo, hi) in ranges.items():
        values = [getattr(h, key) for h in hw]
        assert lo <= min(values) and max(values) <= hi, key
        assert max(values) - min(values) > 0.5 * (hi - lo), key  # drawn, not fixed
    assert all(max(map(abs, h.mocap_misalignment_deg)) <= 3.0 for h in hw)
    assert all(max(map(abs, h.level_bias_deg)) <= 2.0 for h in hw)
    assert {s.scenario.roof.profile.kind for s in specs} == {"flat", "corrugated", "trapezoidal", "shingle"}
    assert all(s.mode_3d == "on" for s in specs)
    assert all(len(s.scenario.faults.gusts) == 2 for s in specs)


def test_the_ablation_sets_are_paired_runs_that_differ_by_one_source_each() -> None:
    _, specs = load_and_expand("sim/scenarios/ablation-hardware.yaml")
    typical = load_scenario("hardware").hardware
    sets: dict[str, list] = {}
    for s in specs:
        sets.setdefault(s.set_name, []).append(s.scenario)
    assert all(len(runs) == 9 for runs in sets.values())
    ideal, every = sets.pop("ideal"), sets.pop("all")
    assert sorted({sc.roof.incline_deg for sc in ideal}) == [11.3, 20.6, 30.5]
    assert all(sc.hardware == type(typical)() for sc in ideal)
    assert all(sc.hardware == typical for sc in every)
    sources = set()
    for runs in sets.values():
        for sc, base in zip(runs, ideal, strict=True):
            # The same run as "ideal" (seed, roof, mismatch, noise) but for the hardware section ...
            assert sc.model_copy(update={"hardware": base.hardware, "name": base.name}) == base
            changed = {k for k, v in sc.hardware.model_dump().items() if v != base.hardware.model_dump()[k]}
            # ... where exactly one knob is on, at its typical value.
            assert len(changed) == 1
            (key,) = changed
            assert getattr(sc.hardware, key) == getattr(typical, key)
            sources.add(key)
    typical_on = {k for k, v in typical.model_dump().items() if v != type(typical)().model_dump()[k]}
    assert sources == typical_on  # every source of the typical profile has its set
