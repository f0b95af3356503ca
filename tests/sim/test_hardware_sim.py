"""The hardware models inside the lockstep world (PyBullet): where each one acts, and the ideal default."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from uamflight.model.frames import matrix_to_euler, quat_to_matrix
from uamflight_sim.plant.hardware import DEG
from uamflight_sim.scenario import Scenario, load_scenario
from uamflight_sim.scenario.hardware import HardwareConfig
from uamflight_sim.system import SimulatedSystem

pytestmark = pytest.mark.sitl


def scenario(**hw: object) -> Scenario:
    return Scenario.model_validate({"roof": {"present": False}, "hardware": hw})


def test_schema_is_off_by_default_bounded_and_strict() -> None:
    assert not Scenario().hardware.any
    assert Scenario().roof.profile.kind == "flat"
    assert load_scenario("hardware").hardware.any
    with pytest.raises(ValidationError):
        HardwareConfig(servo_backlash_deg=10.0)
    with pytest.raises(ValidationError):
        HardwareConfig(mocap_latency_s=-0.01)
    with pytest.raises(ValidationError):
        HardwareConfig.model_validate({"servo_backlash": 1.0})  # extra="forbid": a typo is an error


def test_default_core_builds_no_hardware_model(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = SimulatedSystem(vehicle, Scenario(roof={"present": False}))  # type: ignore[arg-type]
    try:
        assert core.joint_hw is None and core.servos.hw is None
    finally:
        core.close()


def test_zero_offsets_reach_the_app_but_not_the_truth(vehicle) -> None:  # type: ignore[no-untyped-def]
    sc = scenario(joint_zero_offset_deg_std=2.0)
    core = SimulatedSystem(
        vehicle, sc.model_copy(update={"noise": sc.noise.model_copy(update={"joint_position_counts": 0.0})})
    )
    try:
        assert core.joint_hw is not None
        z = core.joint_hw.zero_offset_rad
        core.run_for(1.0)
        q_app = core.out_arms[-1][1]
        q_true = [s[0] for s in core.servos.true_states()]
        goal = core.servos.target
        for j in range(6):
            res = 2 * math.pi / 4096 / core.servos.ratio[j]
            assert q_app[j] - q_true[j] == pytest.approx(z[j], abs=res)  # the app is off by z ...
            assert q_app[j] == pytest.approx(goal[j], abs=0.6 * DEG)  # ... and reads (nearly) its goal
        assert max(abs(v) for v in z) > 0.5 * DEG
    finally:
        core.close()


def test_joint_state_latency_and_current_lsb(vehicle) -> None:  # type: ignore[no-untyped-def]
    def arms(sc: Scenario) -> list[tuple[float, list[float], list[float], list[float]]]:
        core = SimulatedSystem(vehicle, sc)
        try:
            out = []
            for _ in range(500):
                core.step()
                out += core.out_arms
                core.drain()
            return out
        finally:
            core.close()

    ideal = arms(scenario(servo_current_lsb_a=0.0065))  # same seed; no latency
    late = arms(scenario(servo_current_lsb_a=0.0065, joint_state_latency_s=0.04))
    assert [s[0] for s in late] == [s[0] for s in ideal]  # delivered at the bus times ...
    for k in range(4, len(late)):
        assert late[k][1:] == ideal[k - 4][1:]  # ... with the state of 40 ms (4 cycles) before
    for _, _, _, cur in ideal:
        for a in cur:
            assert abs(a / 0.0065 - round(a / 0.0065)) < 1e-6


def test_mocap_latency_delays_the_estimate(vehicle) -> None:  # type: ignore[no-untyped-def]
    sc = scenario(mocap_latency_s=0.02)
    sc = sc.model_copy(update={"noise": sc.noise.model_copy(update={"mocap_position_m": 0.0})})
    core = SimulatedSystem(vehicle, sc)
    try:
        core.ap.arm(0.0)
        core.ap.takeoff(0.0, 1.0)
        truth: dict[int, tuple[float, float, float]] = {}
        while core.t_s < 3.0:
            k = core.k
            core.step()
            if k % core.ap.div_pos == 0:
                truth[k] = core.true_pos
                if k - 20 in truth:  # 20 ms at 1 kHz: exactly one position period before
                    assert core.ap.pos == pytest.approx(truth[k - 20], abs=1e-12)
            core.drain()
        assert core.true_pos[2] < -0.5  # it climbed: the delay was tested on a moving vehicle
    finally:
        core.close()


def test_level_bias_is_in_the_estimate_while_the_hovering_body_is_level(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = SimulatedSystem(vehicle, scenario(level_bias_deg=(1.0, -1.0)), seed=4)
    try:
        core.ap.arm(0.0)
        core.ap.takeoff(0.0, 1.0)
        rp = []
        while core.t_s < 8.0:
            core.step()
            core.drain()
            if core.t_s > 5.0 and core.k % 20 == 0:
                roll, pitch, _ = matrix_to_euler(quat_to_matrix(core.true_q))
                e_roll, e_pitch, _ = matrix_to_euler(quat_to_matrix(core.ap.q))
                rp.append((roll, pitch, e_roll, e_pitch))
        roll, pitch, e_roll, e_pitch = np.mean(rp, axis=0) / DEG
        # Holding position needs a level body; the position loop's integrator absorbs the biased estimate,
        # which the app then reads 1 deg off the true attitude.
        assert abs(roll) < 0.2 and abs(pitch) < 0.2
        assert e_roll - roll == pytest.approx(1.0, abs=0.05)
        assert e_pitch - pitch == pytest.approx(-1.0, abs=0.05)
    finally:
        core.close()


def test_arms_resting_on_the_roof_do_not_chatter(vehicle) -> None:  # type: ignore[no-untyped-def]
    """Feeding PyBullet's stiff contact torque back into the targets made a limit cycle (torque std ~3 N m);
    a touching arm holds its targets and reads the compliant chain's load instead."""
    from uamflight_sim.plant.poses import landing_joints, rest_on_roof

    sc = load_scenario("paper-30.5").model_copy(update={"hardware": load_scenario("hardware").hardware})
    core = SimulatedSystem(vehicle, sc)
    try:
        joints = landing_joints(vehicle, sc.roof.incline_deg)
        core.place_at_rest(*rest_on_roof(vehicle, sc.roof, joints), joints)
        core.run_for(0.5)
        taus, reads = [], []
        for _ in range(150):
            core.run_for(0.01)
            taus.append([s[2] for s in core.servos.true_states()])
            reads.append(core.out_arms[-1][1])
            core.drain()
        assert core.joint_hw is not None and all(core.joint_hw.touching)
        assert float(np.max(np.std(taus, axis=0))) < 0.1  # N m
        assert float(np.max(np.std(reads, axis=0))) < 0.2 * DEG
        # Both arms press on the roof: the encoders differ from the goals by the seen share only.
        goal = core.servos.target
        for j in range(6):
            assert abs(reads[-1][j] - goal[j]) < 5.0 * DEG
    finally:
        core.close()


@pytest.mark.parametrize("seed", [1101, 2001, 3001])
def test_stowed_arms_on_the_ground_read_their_goal(vehicle, seed: int) -> None:  # type: ignore[no-untyped-def]
    """Stowed, the end-effectors rest on the ground: a contact like the roof's. Treated as a free arm, the
    stiff motor pushed to stall and the encoders stayed 5 deg off (the preflight waited for 0.02 rad)."""
    sc = load_scenario("paper-11.3").model_copy(update={"hardware": load_scenario("hardware").hardware})
    core = SimulatedSystem(vehicle, sc, seed=seed)
    try:
        for side, first in (("right", 0), ("left", 3)):
            core.servos.command(first, vehicle.arms[side].stowed_q_rad, 1.0)
        core.run_for(3.0)
        q, goal = core.out_arms[-1][1], core.servos.target
        assert core.joint_hw is not None and all(core.joint_hw.touching)
        assert max(abs(a - b) for a, b in zip(q, goal, strict=True)) < 0.02
    finally:
        core.close()
