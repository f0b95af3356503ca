"""The unseen-deflection correction (model.deflection) and its use in the roof estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.model.arm import forward_kinematics
from uamflight.model.deflection import contact_force_body, deflection_shift_world, gravity_joint_torque
from uamflight.model.frames import euler_to_matrix, matrix_to_quat
from uamflight.model.roof_estimate import PlaneContact, estimate_roof

UP_BODY = np.array([0.0, 0.0, -1.0])  # FRD: up is -z


def test_the_force_along_the_normal_is_recovered_from_its_moment() -> None:
    r = np.array([0.02, 0.4, 0.5])
    F = 2.5 * UP_BODY
    tau = np.cross(r, F)
    got = contact_force_body((float(tau[0]), float(tau[1]), float(tau[2])), r, UP_BODY)
    assert got == pytest.approx(F)
    # A torque that a pushing force cannot give (pulling), and a force line through the CoM: no force.
    assert np.all(contact_force_body((-tau[0], -tau[1], -tau[2]), r, UP_BODY) == 0.0)
    assert np.all(contact_force_body((1.0, 0.0, 0.0), 0.3 * UP_BODY, UP_BODY) == 0.0)


def test_the_shift_is_the_forward_kinematics_of_the_deflected_joints(vehicle: VehicleConfig) -> None:
    arm = vehicle.arms["right"]
    q = (1.4, 0.05, 1.7)
    p = forward_kinematics(q, arm)
    C = (0.008, 0.0, 0.011)
    F = 3.0 * UP_BODY
    tau = np.cross(p, F)
    R = euler_to_matrix(0.02, -0.01, 0.5)
    shift = deflection_shift_world(
        q, arm, C, tuple(float(v) for v in tau), tuple(float(v) for v in p), (0.0, 0.0, 0.0), R, R @ UP_BODY
    )  # type: ignore[arg-type]
    # What the joints do under J^T F: FK at the deflected angles, to first order.
    from uamflight.model.arm import jacobian

    dq = np.asarray(C) * (jacobian(q, arm).T @ F + gravity_joint_torque(q, arm, R))
    want = R @ (forward_kinematics(tuple(np.asarray(q) + dq), arm) - p)  # type: ignore[arg-type]
    assert shift == pytest.approx(want, rel=0.03, abs=1e-5)  # first order: 1 % off at 5 mm
    assert float(np.linalg.norm(shift)) > 5e-4  # a few tenths of a millimetre and more: worth correcting
    zero = deflection_shift_world(
        q, arm, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, 0.4, 0.5), (0, 0, 0), R, UP_BODY
    )
    assert np.all(zero == 0.0)


def test_the_arms_own_weight_loads_its_joints(vehicle: VehicleConfig) -> None:
    arm = vehicle.arms["right"]
    level = np.eye(3)
    # Hanging straight down (q1 = pi): no torque; held out sideways (q1 = pi / 2): each link's weight times
    # its midpoint's reach, on the pivot.
    assert gravity_joint_torque((math.pi, 0.0, 0.0), arm, level) == pytest.approx(np.zeros(3), abs=1e-6)
    L1, L2, L3 = arm.link_lengths_m
    m1, m2, m3 = arm.link_masses_kg
    reach = m1 * L1 / 2 + m2 * (L1 + L2 / 2) + m3 * (L1 + L2 + L3 / 2)
    out = gravity_joint_torque((math.pi / 2, 0.0, 0.0), arm, level)
    assert abs(out[0]) == pytest.approx(9.80665 * reach, rel=1e-6)


def test_the_roof_estimate_takes_the_deflection_out(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    """Six contacts pressed by a 20 deg roof's push (along its normal), measured without the unseen
    deflection: the compensated estimate is closer to the plane of the true (deflected) points."""
    C = (0.02, 0.0, 0.03)
    incline = math.radians(20.0)
    n_up = np.array([0.0, math.sin(incline), -math.cos(incline)])  # NED, downhill +y
    R = np.eye(3)
    q_wxyz = matrix_to_quat(R)
    contacts = []
    for k, dx in enumerate((0.0, 0.25, -0.25)):
        for side, q in (("right", (1.45, 0.02, 1.75)), ("left", (-1.35, -0.02, -1.6))):
            arm = vehicle.arms[side]  # type: ignore[index]
            p_meas = forward_kinematics(q, arm)
            F = 4.0 * (R.T @ n_up)
            tau = np.cross(p_meas, F)
            pos = np.array([dx, 0.0, -1.0 + 0.01 * k])
            contacts.append(
                PlaneContact(
                    side,
                    tuple(float(v) for v in pos + R @ p_meas),  # type: ignore[arg-type]
                    tuple(float(v) for v in p_meas),  # type: ignore[arg-type]
                    q,
                    q_wxyz,
                    tuple(float(v) for v in tau),  # type: ignore[arg-type]
                )
            )
    # The true points: measured + shift; their own plane is the reference.
    from uamflight.model.surface import fit_plane

    truth = fit_plane(
        [
            np.asarray(c.point_world_m)
            + deflection_shift_world(
                c.q_rad, vehicle.arms[c.arm], C, c.tau_nm, c.p_body_m, (0, 0, 0), R, n_up
            )
            for c in contacts
        ]  # type: ignore[arg-type, index]
    )
    plain = estimate_roof(contacts, vehicle, mission.surface, R, (0.0, 0.0, -1.0)).plane
    comp_surface = mission.surface.model_copy(
        update={"unseen_compliance_rad_per_nm": {"right": C, "left": C}}
    )
    comp = estimate_roof(contacts, vehicle, comp_surface, R, (0.0, 0.0, -1.0)).plane
    assert abs(comp.incline_deg - truth.incline_deg) < 0.3 * abs(plain.incline_deg - truth.incline_deg)
