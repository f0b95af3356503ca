"""The plan phase's plane carries its 95 % interval (model.plane_uncertainty) from the contacts' joints
and attitudes, with the configured sources; without them it carries none."""

from __future__ import annotations

import math

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.mission import phases
from uamflight.mission.result import ContactRecord
from uamflight.mission.runner import Mission
from uamflight.model.arm import forward_kinematics
from uamflight.model.frames import euler_to_quat, quat_to_matrix
from uamflight.model.plane_uncertainty import Sources, contact_geometry, plane_interval

POS = (1.0, 0.0, -1.5)
Q_WXYZ = euler_to_quat(0.01, -0.02, math.radians(90.0))
JOINTS = {
    "right": (1.60, 0.05, 1.70),
    "left": (-1.55, -0.05, -1.75),
}


def _contact(
    vehicle: VehicleConfig, arm: str, pos: tuple[float, float, float], with_joints: bool
) -> ContactRecord:
    q = JOINTS[arm]
    pb = forward_kinematics(q, vehicle.arms[arm])  # type: ignore[index]
    pw = quat_to_matrix(Q_WXYZ) @ pb + pos
    body = (float(pb[0]), float(pb[1]), float(pb[2]))
    world = (float(pw[0]), float(pw[1]), float(pw[2]))
    rec = ContactRecord(arm, 1.0, 0.9, world, body, (0.8, 0.0, 0.0), 5.0)  # type: ignore[arg-type]
    if with_joints:
        rec.q_rad, rec.q_wxyz = q, Q_WXYZ
    return rec


def _mission(vehicle: VehicleConfig, cfg: MissionConfig) -> Mission:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, cfg)
    w.flight.put_in_air(POS)
    w.flight.yaw_rad = math.radians(90.0)
    return m


@pytest.mark.parametrize("n", [2, 3])
def test_the_plan_phase_plane_carries_the_interval_of_its_contacts(
    vehicle: VehicleConfig, mission: MissionConfig, n: int
) -> None:
    m = _mission(vehicle, mission)
    shifted = (POS[0], POS[1] + 0.25, POS[2])  # the 3-D mode's body-x shift (nose east)
    contacts = [_contact(vehicle, "right", POS, True), _contact(vehicle, "left", POS, True)]
    if n == 3:
        contacts.append(_contact(vehicle, "right", shifted, True))
    m.record.result.contacts[:] = contacts
    plane = phases.estimate_plane(m.io, m.record, vehicle, mission)
    R = quat_to_matrix(m.io.flight.state().q_wxyz)
    geo = [
        contact_geometry(c.arm, c.point_world_m, c.p_e_body_m, JOINTS[c.arm], Q_WXYZ, vehicle.arms[c.arm])
        for c in contacts
    ]
    axis = (float(R[0, 0]), float(R[1, 0]), float(R[2, 0]))
    want = plane_interval(geo, axis, R, Sources.from_config(mission.surface.uncertainty))
    assert plane.incline_ci95_deg == pytest.approx(want.incline_ci95_deg, rel=1e-9)
    assert plane.incline_ci95_deg > 0.5  # the typical hardware sources: about 1.9 deg
    if n == 2:
        assert plane.heading_ci95_deg is None
    else:
        assert plane.heading_ci95_deg == pytest.approx(want.heading_ci95_deg, rel=1e-9)
    # Tighter sources, narrower interval: the config reaches the phase.
    tight = mission.surface.uncertainty.model_copy(update={"joint_zero_std_deg": 0.1, "level_std_deg": 0.1})
    cfg = mission.model_copy(update={"surface": mission.surface.model_copy(update={"uncertainty": tight})})
    narrow = phases.estimate_plane(m.io, m.record, vehicle, cfg)
    assert narrow.incline_deg == plane.incline_deg
    assert narrow.incline_ci95_deg is not None and narrow.incline_ci95_deg < 0.5 * plane.incline_ci95_deg


def test_a_contact_without_its_joints_leaves_the_interval_unknown(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    m = _mission(vehicle, mission)
    m.record.result.contacts[:] = [
        _contact(vehicle, "right", POS, True),
        _contact(vehicle, "left", POS, False),
    ]
    plane = phases.estimate_plane(m.io, m.record, vehicle, mission)
    assert plane.incline_ci95_deg is None and plane.heading_ci95_deg is None
