"""Arms: servo accuracy and speed; contact with a roof: ground truth and the body torque it makes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import no_roof

from uamflight.config import load_mission
from uamflight.model.arm import inverse_kinematics
from uamflight.model.observer import MomentumObserver
from uamflight_sim.plant.poses import landing_joints, rest_on_roof
from uamflight_sim.scenario import Scenario, load_scenario
from uamflight_sim.system import SimulatedSystem

pytestmark = pytest.mark.sitl


def test_arms_reach_targets_within_half_a_degree_at_the_speed_limit(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = SimulatedSystem(vehicle, no_roof())
    core.ap.pos = (0.0, 0.0, -2.0)
    from uamflight_sim.plant.poses import Vec3  # noqa: F401

    core.world.place((0.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0), {})
    import pybullet as p

    p.setGravity(0, 0, 0, physicsClientId=core.world.cid)  # the arms alone, no falling vehicle
    target = {"right": (math.pi / 3, 0.2, 1.2), "left": (-math.pi / 3, -0.3, -1.0)}
    core.servos.command(0, target["right"], 0.5)
    core.servos.command(3, target["left"], 0.3)
    speeds = []
    for _ in range(60):
        core.run_for(0.1)
        speeds.append([abs(s[1]) for s in core.servos.true_states()])
    q = [s[0] for s in core.servos.true_states()]
    want = [*target["right"], *target["left"]]
    assert np.max(np.abs(np.array(q) - want)) < math.radians(0.5)
    peak = np.max(np.array(speeds), axis=0)
    limits = [0.5] * 3 + [0.3] * 3
    for j in range(6):
        if abs(want[j] - vehicle.arms["right" if j < 3 else "left"].stowed_q_rad[j % 3]) > 0.3:
            assert peak[j] == pytest.approx(limits[j], rel=0.03), (j, peak[j])
    # The bus reports the joint angle to the servo resolution (4096 counts / rev at the servo shaft).
    qs, _, cur = core.servos.read()
    for j in range(6):
        res = 2 * math.pi / 4096 / core.servos.ratio[j]
        assert abs(qs[j] - q[j]) < 5 * res
    assert all(math.isfinite(c) for c in cur)
    core.close()


def test_end_effector_on_a_20_deg_roof_touches_and_rolls_the_body(vehicle) -> None:  # type: ignore[no-untyped-def]
    sc = Scenario.from_slope(20.0, 90.0)
    core = SimulatedSystem(vehicle, sc)
    mission = load_mission()
    obs = MomentumObserver.from_config(vehicle, mission.observer)
    probe = mission.probing.pose_q_rad
    core.servos.command(0, probe["right"], 0.5)
    core.servos.command(3, (-0.5, 0.0, 0.0), 0.5)  # left arm up, clear of the roof rising to the west
    ap = core.ap
    ap.arm(0.0)
    ap.takeoff(0.0, 1.6)  # climb clear of the roof first
    core.run_for(6.0)
    core.drain()
    # Hover 0.25 m above the roof centre (top surface at z = -0.8); the roof is 0.38 m below the right
    # end-effector's start (body (0, 0.35, 0.1)).
    goal = (1.5, 0.0, -1.05)
    taus: list[tuple[float, float, float, float]] = []

    def run(seconds: float) -> None:
        for _ in range(round(seconds / core.dt_s)):
            if core.k % 20 == 0:
                ap.set_setpoint(core.t_s, "position", goal, 0.0)
                if ap.mode != "offboard":
                    ap.start_offboard(core.t_s)
            core.step()
            for t, u in core.out_motors:
                obs.set_motors(t, u)
            for t, q, qd, _ in core.out_arms:
                obs.set_arms(t, tuple(q[:3]), tuple(qd[:3]), tuple(q[3:]), tuple(qd[3:]))
            for t, x, y, z in core.out_gyro:
                taus.append((t, *obs.update(t, x, y, z)))
            core.drain()

    run(8.0)
    assert core.first_contact_s == {}
    base = np.array(taus[-250:])[:, 1:].mean(axis=0)  # hover residual in this pose (bias)
    q_down = inverse_kinematics((0.0, 0.36, 0.5), vehicle.arms["right"], q_near=probe["right"])
    core.servos.command(0, tuple(q_down), 0.3)
    run(6.0)
    assert "right" in core.first_contact_s and "left" not in core.first_contact_s
    links = {c.link for c in core.world.contacts() if c.other == "roof"}
    assert "right_ee" in links
    tail = np.array([r for r in taus if r[0] > core.first_contact_s["right"] + 0.5])
    # The roof pushes the right (+y) end-effector up: a negative roll torque on the body.
    assert float(np.mean(tail[:, 1]) - base[0]) < -0.4
    core.close()


def test_one_newton_metre_external_torque_is_observed_within_5_percent(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = SimulatedSystem(vehicle, no_roof())
    obs = MomentumObserver.from_config(vehicle, load_mission().observer)
    ap = core.ap
    ap.arm(0.0)
    ap.takeoff(0.0, 1.5)
    taus = []
    for phase, seconds in (("hover", 8.0), ("torque", 5.0)):
        if phase == "torque":
            core.set_external_torque((1.0, 0.0, 0.0))
        for _ in range(round(seconds / core.dt_s)):
            core.step()
            for t, u in core.out_motors:
                obs.set_motors(t, u)
            for t, q, qd, _ in core.out_arms:
                obs.set_arms(t, tuple(q[:3]), tuple(qd[:3]), tuple(q[3:]), tuple(qd[3:]))
            for t, x, y, z in core.out_gyro:
                taus.append((t, *obs.update(t, x, y, z)))
            core.drain()
    a = np.array(taus)
    before = a[(a[:, 0] > 5.0) & (a[:, 0] < 8.0), 1:].mean(axis=0)
    after = a[a[:, 0] > 10.0, 1:].mean(axis=0)
    d = after - before
    assert d[0] == pytest.approx(1.0, rel=0.05), d
    assert abs(d[1]) < 0.05 and abs(d[2]) < 0.05
    core.close()


def test_resting_on_a_30_deg_roof_does_not_slide(vehicle) -> None:  # type: ignore[no-untyped-def]
    sc = load_scenario("paper-30.5")
    core = SimulatedSystem(vehicle, sc)
    joints = landing_joints(vehicle, sc.roof.incline_deg)
    origin, q = rest_on_roof(vehicle, sc.roof, joints)
    core.place_at_rest(origin, q, joints)
    core.run_for(1.0)  # settle onto the four contacts
    core.read_state(full=True)
    p0 = np.array(core.true_pos)
    links = {c.link for c in core.world.contacts() if c.other == "roof"}
    assert links == {"foot_0", "foot_1", "right_ee", "left_ee"}
    core.run_for(5.0)
    core.read_state(full=True)
    slide = float(np.linalg.norm(np.array(core.true_pos) - p0))
    print(f"slide on 30.5 deg in 5 s: {slide * 1000:.3f} mm")
    assert slide < 0.005
    # Friction is what holds it: at mu 0.3 (< tan 30.5 deg) it slides.
    core.close()
    slippery = load_scenario("paper-30.5").model_copy(
        update={"roof": sc.roof.model_copy(update={"friction": 0.3})}
    )
    core = SimulatedSystem(vehicle, slippery)
    core.place_at_rest(origin, q, joints)
    core.run_for(1.0)
    core.read_state(full=True)
    p0 = np.array(core.true_pos)
    core.run_for(1.0)
    core.read_state(full=True)
    assert float(np.linalg.norm(np.array(core.true_pos) - p0)) > 0.05
    core.close()
