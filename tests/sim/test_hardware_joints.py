"""plant.hardware's joint chain (pure, no PyBullet): zero offsets, dead bands, compliance, contact load."""

from __future__ import annotations

import math

import pytest

from uamflight_sim.plant.hardware import (
    DEG,
    TAKE_UP_NM,
    ZERO_OFFSET_MAX_DEG,
    ChainJoint,
    JointHardware,
    dead_band,
)
from uamflight_sim.scenario.hardware import HardwareConfig

RATIOS = (4.0, 1.0, 2.0, 4.0, 1.0, 2.0)
STALL = (7.6, 4.9, 5.8, 7.6, 4.9, 5.8)


def joints(**kw: float) -> JointHardware:
    return JointHardware(HardwareConfig(**kw), RATIOS, STALL, (0.273, 0.273), seed=7, bus_dt_s=0.01)


def test_zero_offsets_are_drawn_once_per_seed_with_the_std() -> None:
    a = joints(joint_zero_offset_deg_std=1.0).zero_offset_rad
    assert a == joints(joint_zero_offset_deg_std=1.0).zero_offset_rad  # same seed, same draw
    other = JointHardware(
        HardwareConfig(joint_zero_offset_deg_std=1.0), RATIOS, STALL, (0.273, 0.273), 8, 0.01
    )
    assert other.zero_offset_rad != a
    many = [
        z
        for s in range(300)
        for z in JointHardware(
            HardwareConfig(joint_zero_offset_deg_std=1.0), RATIOS, STALL, (0.273, 0.273), s, 0.01
        ).zero_offset_rad
    ]
    std = math.sqrt(sum(z * z for z in many) / len(many)) / DEG
    assert 0.93 < std < 1.07
    assert joints().zero_offset_rad == [0.0] * 6


def test_zero_offsets_stay_within_the_largest_seen_in_practice() -> None:
    wide = [
        z
        for s in range(100)
        for z in JointHardware(
            HardwareConfig(joint_zero_offset_deg_std=3.0), RATIOS, STALL, (0.273, 0.273), s, 0.01
        ).zero_offset_rad
    ]
    assert max(abs(z) for z in wide) == pytest.approx(ZERO_OFFSET_MAX_DEG * DEG)  # 600 draws reach it
    assert sum(abs(z) >= ZERO_OFFSET_MAX_DEG * DEG for z in wide) < 0.15 * len(wide)


def test_the_servo_drives_the_apps_angle_so_the_true_joint_is_off_by_the_zero_error() -> None:
    hw = joints(joint_zero_offset_deg_std=2.0)
    goal = 0.3
    for j in range(6):
        q_true = hw.target(j, goal)  # a free, unloaded joint reaches PyBullet's target
        assert q_true == pytest.approx(goal - hw.zero_offset_rad[j])
        assert hw.encoder(j, q_true, goal) == pytest.approx(goal)  # the app reads its goal back


def test_dead_band_takes_up_along_the_load() -> None:
    w = 1.0 * DEG
    assert dead_band(0.0, w, 0.05) == 0.0
    assert dead_band(1.0, w, 0.05) == pytest.approx(w / 2)
    assert dead_band(-1.0, w, 0.05) == pytest.approx(-w / 2)
    assert dead_band(0.025, w, 0.05) == pytest.approx(w / 4)
    assert dead_band(1.0, 0.0, 0.05) == 0.0


def test_servo_errors_are_seen_and_stage_errors_are_not() -> None:
    hw = joints(
        servo_backlash_deg=1.0,
        servo_compliance_deg_per_nm=2.0,
        ext_stage_backlash_deg=0.5,
        ext_stage_compliance_deg_per_nm=0.5,
    )
    tau_motor = [1.0, 1.0, 1.0, -1.0, -1.0, -1.0]  # holding against a load of -1 / +1 N m
    hw.update(tau_motor)  # the first update sets the deflections at once
    goal = 0.2
    for j, r in enumerate(RATIOS):
        load = -tau_motor[j]
        seen = (0.5 * DEG / r) * math.copysign(1.0, load) + 2.0 * DEG / r**2 * load
        unseen = (0.25 * DEG * math.copysign(1.0, load) + 0.5 * DEG * load) if r != 1.0 else 0.0
        assert hw.e_servo[j] == pytest.approx(seen)
        assert hw.e_ext[j] == pytest.approx(unseen)
        q_true = hw.target(j, goal)
        # The encoder shows the servo's tracking error, not the stage's deflection.
        assert hw.encoder(j, q_true, goal) == pytest.approx(goal + seen)
        assert q_true - goal == pytest.approx(seen + unseen)


def test_deflections_follow_the_load_through_the_servo_loop_filter() -> None:
    hw = joints(ext_stage_compliance_deg_per_nm=1.0)
    hw.update([0.0] * 6)
    steps = 0
    while abs(hw.e_ext[0] - (-1.0 * DEG)) > 0.01 * DEG:
        hw.update([1.0] * 6)
        steps += 1
    assert 10 < steps < 40  # ~ 4.6 time constants of 40 ms at 10 ms per cycle
    assert hw.e_ext[1] == 0.0  # q2 has no external stage


def test_a_touching_arm_holds_its_target_and_reads_the_chain_load() -> None:
    hw = joints(servo_compliance_deg_per_nm=2.0, ext_stage_compliance_deg_per_nm=0.5, link_flex_m_per_n=2e-4)
    hw.update([0.0] * 6)
    hw.touching = [True] * 3 + [False] * 3
    before = list(hw.e_ext)
    assert all(j >= 3 for j in hw.update([7.6] * 6))  # only the free arm's targets move
    assert hw.e_ext[:3] == before[:3]
    goal = 0.5
    held = -1.0 * DEG  # the roof holds each joint 1 deg short of its goal
    for j in range(3):
        ch = hw.chain[j]
        read = hw.encoder(j, goal + held, goal)
        load = ch.load_for(held, STALL[j])
        assert ch.total(load) == pytest.approx(held)
        # Encoder = goal + seen deflection: the app sees only the servo's share of the shortfall.
        assert read == pytest.approx(goal + ch.seen(load))
        if j == 1:  # q2: no external stage, no flex: the servo takes the whole shortfall, all seen
            assert read - goal == pytest.approx(held)
        else:
            assert abs(read - goal) < 0.9 * abs(held)
    # The elbow's flex adds a compliance k / L3^2: more unseen share than q2 (no stage, no flex).
    assert hw.chain[2].c_f == pytest.approx(2e-4 / 0.273**2)
    assert hw.chain[1].c_f == 0.0


def test_the_contact_load_is_capped_at_stall() -> None:
    ch = ChainJoint(0.0, 0.01, TAKE_UP_NM, 0.0, 0.01, 0.0)
    assert ch.load_for(-10.0, 5.0) == -5.0
    assert ch.load_for(10.0, 5.0) == 5.0
    assert ch.load_for(0.02, 5.0) == pytest.approx(1.0)
    rigid = ChainJoint(0.0, 0.0, TAKE_UP_NM, 0.0, 0.0, 0.0)
    assert rigid.seen(rigid.load_for(0.01, 5.0)) == 0.0


def test_targets_are_resent_only_when_they_moved_enough() -> None:
    hw = joints(ext_stage_compliance_deg_per_nm=0.5)
    assert hw.update([1.0] * 6) == [0, 2, 3, 5]  # the joints with a stage; q2 has none
    for j in range(6):
        hw.sent_target(j, 0.0)
    assert hw.update([1.0] * 6) == []  # settled: no PyBullet call
    assert hw.update([1.001] * 6) == []  # 0.5 deg/N m x 1 mN m x filter: far below RESEND_RAD
    assert hw.update([1.5] * 6) == [0, 2, 3, 5]
