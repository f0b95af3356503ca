"""The vehicle built from the config: masses, kinematics equal to arm.py, contacts at rest."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from sim_helpers import no_roof

from uamflight.model.arm import forward_kinematics, sample_joints
from uamflight.model.frames import quat_to_matrix
from uamflight_sim.physics import frames as pf
from uamflight_sim.physics.world import World
from uamflight_sim.plant.poses import roof_frame_ned
from uamflight_sim.scenario import Scenario

pytestmark = pytest.mark.sitl


def test_mass_and_inertia_come_from_the_config(vehicle) -> None:  # type: ignore[no-untyped-def]
    w = World(vehicle, no_roof(mismatch={"link_mass_scale": 1.2}))
    try:
        n = p.getNumJoints(w.body, physicsClientId=w.cid)
        total = sum(p.getDynamicsInfo(w.body, j, physicsClientId=w.cid)[0] for j in range(-1, n))
        assert total == pytest.approx(vehicle.body_mass_kg + 1.2 * vehicle.arm_mass_kg, abs=1e-9)
        info = p.getDynamicsInfo(w.body, -1, physicsClientId=w.cid)
        assert info[2] == pytest.approx(tuple(vehicle.inertia_kg_m2[i][i] for i in range(3)))
        assert info[6] == 0.0 and info[7] == 0.0  # no damping (notes trap 1)
    finally:
        w.close()


def test_end_effector_equals_forward_kinematics_for_random_joints(vehicle) -> None:  # type: ignore[no-untyped-def]
    w = World(vehicle, no_roof())
    try:
        for side in ("right", "left"):
            arm = vehicle.arms[side]
            for q in sample_joints(arm, 20, seed=3):
                w.place((0.3, -0.2, -2.0), (0.9, 0.1, -0.2, 0.3), {side: tuple(q)})
                pos, qb = w.base_pose_pb()
                o = np.array(w.body_origin_ned(pos, qb))
                R = quat_to_matrix(pf.quat_pb_to_ned(qb))
                expect = o + R @ forward_kinematics(q, arm)
                np.testing.assert_allclose(w.end_effector_ned(side), expect, rtol=0, atol=1e-6)  # 1 um
    finally:
        w.close()


def test_starts_at_rest_on_feet_and_end_effectors(vehicle) -> None:  # type: ignore[no-untyped-def]
    w = World(vehicle, no_roof())
    try:
        links = {c.link for c in w.contacts() if c.other == "ground"}
        assert links == {"foot_0", "foot_1", "right_ee", "left_ee"}
        force = sum(c.normal_force_n for c in w.contacts())
        assert force == pytest.approx(vehicle.total_mass_kg * 9.81, rel=0.02)
    finally:
        w.close()


@pytest.mark.parametrize(("incline", "heading"), [(20.6, 90.0), (30.5, 130.0), (0.0, 0.0)])
def test_roof_plane_truth_matches_the_box(vehicle, incline: float, heading: float) -> None:  # type: ignore[no-untyped-def]
    sc = Scenario.from_slope(incline, heading)
    w = World(vehicle, sc)
    try:
        plane = w.roof_plane
        assert plane.present and plane.incline_deg == incline
        n = np.array(plane.normal_ned)
        assert np.degrees(np.arccos(-n[2])) == pytest.approx(incline, abs=1e-9)
        a, _, _ = roof_frame_ned(sc.roof)
        # Downhill: moving along a goes down (+z NED) toward the heading.
        assert a[2] >= 0.0
        if incline > 0:
            assert np.degrees(np.arctan2(a[1], a[0])) % 360 == pytest.approx(heading % 360)
        # A ray straight down through the top-surface centre hits the box top at center_ned_m.
        c = np.array(sc.roof.center_ned_m)
        hit = p.rayTest(
            pf.ned_to_pb(tuple(c - np.array([0, 0, 0.5]))),
            pf.ned_to_pb(tuple(c + np.array([0, 0, 0.5]))),
            physicsClientId=w.cid,
        )[0]
        assert hit[0] == w.roof_id
        np.testing.assert_allclose(pf.pb_to_ned(hit[3]), c, atol=1e-6)
    finally:
        w.close()
