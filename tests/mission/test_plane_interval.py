"""The plan phase's plane carries its 95 % interval (model.plane_uncertainty) from the contacts' joints
and attitudes, with the configured sources; without them it carries none."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import MissionAborted
from uamflight.mission import phases
from uamflight.mission.record import MissionRecord
from uamflight.mission.result import ContactRecord
from uamflight.mission.runner import Mission
from uamflight.model.arm import forward_kinematics
from uamflight.model.frames import euler_to_quat, quat_to_matrix
from uamflight.model.plane_uncertainty import Sources, contact_geometry, plane_interval
from uamflight.reasons import Reason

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
    tight = mission.surface.uncertainty.model_copy(
        update={"joint_zero_std_deg": 0.1, "level_std_deg": 0.1, "roughness_std_m": 0.001}
    )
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


def _grid(vehicle: VehicleConfig, lift_m: dict[int, float]) -> list[ContactRecord]:
    """Six contacts, each arm at three body-x shifts (a 2 x 3 grid); `lift_m` moves some up (NED -z)."""
    out = []
    for k, dx in enumerate((0.0, 0.25, -0.25)):
        for j, arm in enumerate(("right", "left")):
            i = 2 * k + j
            rec = _contact(vehicle, arm, (POS[0], POS[1] + dx, POS[2]), True)
            p = rec.point_world_m
            rec.point_world_m = (p[0], p[1], p[2] - lift_m.get(i, 0.0))
            out.append(rec)
    return out


def test_an_outlying_contact_is_left_out_of_the_plane_and_marked(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    m = _mission(vehicle, mission)
    clean = phases.estimate_plane(m.io, _recorded(m, _grid(vehicle, {})), vehicle, mission)
    assert clean.outliers == () and clean.n_points == 6
    m.record.result.contacts[:] = _grid(vehicle, {3: 0.06})
    plane = phases.estimate_plane(m.io, m.record, vehicle, mission)
    assert plane.outliers == (3,) and plane.n_points == 5
    assert plane.incline_deg == pytest.approx(clean.incline_deg, abs=1e-6)
    marked = [c.outlier_distance_m for c in m.record.result.contacts]
    assert marked[3] == pytest.approx(0.06, abs=0.01) and marked[:3] + marked[4:] == [None] * 5


def _recorded(m: Mission, contacts: list[ContactRecord]) -> MissionRecord:
    m.record.result.contacts[:] = contacts
    return m.record


def test_the_plan_refuses_a_plane_less_sure_than_the_landing_allows(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    m = _mission(vehicle, mission)
    m.record.result.contacts[:] = [
        _contact(vehicle, "right", POS, True),
        _contact(vehicle, "left", POS, True),
    ]
    plane = phases.estimate_plane(m.io, m.record, vehicle, mission)
    assert plane.incline_ci95_deg is not None
    wide = mission.landing.model_copy(update={"max_incline_ci95_deg": plane.incline_ci95_deg + 0.01})
    phases.check_confidence(plane, mission.model_copy(update={"landing": wide}))
    narrow = mission.landing.model_copy(update={"max_incline_ci95_deg": plane.incline_ci95_deg - 0.01})
    with pytest.raises(MissionAborted) as exc:
        phases.check_confidence(plane, mission.model_copy(update={"landing": narrow}))
    assert exc.value.reason == Reason.PLANE_UNCERTAIN and "2 contacts" in str(exc.value)
    off = mission.landing.model_copy(update={"max_incline_ci95_deg": None})
    phases.check_confidence(
        dataclasses.replace(plane, incline_ci95_deg=None), mission.model_copy(update={"landing": off})
    )
    with pytest.raises(MissionAborted):  # an unknown interval is not a sure one
        phases.check_confidence(
            dataclasses.replace(plane, incline_ci95_deg=None), mission.model_copy(update={"landing": wide})
        )
