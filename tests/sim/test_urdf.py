"""uamflight_sim.physics.urdf on its own (no PyBullet): the generated URDF carries the vehicle config's
numbers."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from uamflight.config import VehicleConfig
from uamflight_sim.physics.urdf import STOP_BEYOND_LIMIT_RAD, SimVehicleParams, build_urdf
from uamflight_sim.physics.world import sim_params
from uamflight_sim.scenario import Scenario


def _parse(vehicle: VehicleConfig, params: SimVehicleParams) -> ET.Element:
    return ET.fromstring(build_urdf(vehicle, params).split("\n", 1)[1])


def _mass(root: ET.Element, link: str) -> float:
    el = root.find(f"link[@name='{link}']/inertial/mass")
    assert el is not None
    return float(el.attrib["value"])


def _xyz(el: ET.Element | None) -> tuple[float, ...]:
    assert el is not None
    return tuple(float(v) for v in el.attrib["xyz"].split())


def test_masses_sum_to_the_vehicle_and_the_body_inertia_is_the_configs(vehicle: VehicleConfig) -> None:
    params = sim_params(vehicle, Scenario())
    root = _parse(vehicle, params)
    links = [el.attrib["name"] for el in root.findall("link")]
    assert sum(_mass(root, name) for name in links) == pytest.approx(vehicle.total_mass_kg)
    inertia = root.find("link[@name='body']/inertial/inertia")
    assert inertia is not None
    diag = tuple(float(inertia.attrib[k]) for k in ("ixx", "iyy", "izz"))
    assert diag == pytest.approx(tuple(vehicle.inertia_kg_m2[i][i] for i in range(3)))
    assert _xyz(root.find("link[@name='body']/inertial/origin")) == pytest.approx(vehicle.com_offset_body_m)


def test_mismatch_scales_the_masses_and_inertia(vehicle: VehicleConfig) -> None:
    mm = {"body_mass_scale": 1.1, "link_mass_scale": 0.8, "inertia_scale": 1.2}
    params = sim_params(vehicle, Scenario.model_validate({"mismatch": mm}))
    root = _parse(vehicle, params)
    assert _mass(root, "body") == pytest.approx(1.1 * vehicle.body_mass_kg)
    for side, arm in vehicle.arms.items():
        for i, m in enumerate(arm.link_masses_kg):
            assert _mass(root, f"{side}_l{i + 1}") == pytest.approx(0.8 * m)
    inertia = root.find("link[@name='body']/inertial/inertia")
    assert inertia is not None
    assert float(inertia.attrib["ixx"]) == pytest.approx(1.2 * vehicle.inertia_kg_m2[0][0])


def test_joints_sit_at_the_pivots_and_link_tips(vehicle: VehicleConfig) -> None:
    root = _parse(vehicle, sim_params(vehicle, Scenario()))
    for side, arm in vehicle.arms.items():
        l1, l2, l3 = arm.link_lengths_m
        j = {el.attrib["name"]: el for el in root.findall("joint")}
        assert _xyz(j[f"{side}_q1"].find("origin")) == pytest.approx(arm.pivot_body_m)
        assert _xyz(j[f"{side}_q2"].find("origin")) == pytest.approx((0.0, 0.0, -l1))
        assert _xyz(j[f"{side}_q3"].find("origin")) == pytest.approx((0.0, 0.0, -l2))
        axes = [_xyz(j[f"{side}_q{k}"].find("axis")) for k in (1, 2, 3)]
        assert axes == [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)]  # Rx, Ry, Rx as model.arm
        for k, lim in enumerate(arm.limits):
            limit = j[f"{side}_q{k + 1}"].find("limit")
            assert limit is not None
            # The mechanical stops: the configured limits plus the margin a zero error needs.
            assert float(limit.attrib["lower"]) == lim.min_rad - STOP_BEYOND_LIMIT_RAD
            assert float(limit.attrib["upper"]) == lim.max_rad + STOP_BEYOND_LIMIT_RAD
        # The end-effector sphere at l3's tip, with the configured radius.
        spheres = root.findall(f"link[@name='{side}_l3']/collision")
        ee = [c for c in spheres if c.find("geometry/sphere") is not None]
        assert len(ee) == 1
        assert _xyz(ee[0].find("origin")) == pytest.approx((0.0, 0.0, -l3))
        sphere = ee[0].find("geometry/sphere")
        assert sphere is not None and float(sphere.attrib["radius"]) == arm.end_effector_radius_m


def test_the_feet_are_spheres_of_the_body(vehicle: VehicleConfig) -> None:
    root = _parse(vehicle, sim_params(vehicle, Scenario()))
    feet = [c for c in root.findall("link[@name='body']/collision") if c.find("geometry/sphere") is not None]
    centres = np.array([_xyz(c.find("origin")) for c in feet])
    np.testing.assert_allclose(centres, np.asarray(vehicle.landing_gear.feet_body_m), atol=1e-12)
    radii = {float(c.find("geometry/sphere").attrib["radius"]) for c in feet}  # type: ignore[union-attr]
    assert radii == {vehicle.landing_gear.foot_radius_m}
