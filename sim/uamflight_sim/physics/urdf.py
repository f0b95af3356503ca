"""The vehicle as a URDF generated from the VehicleConfig (no hand-written numbers).

Every length is body FRD (x forward, y right, z down), origin at the body origin (the arm pivots'
reference, where the rotors and feet are given). Link tree:

    body (base: box, mass, inertia about its CoM; the feet are spheres of its own collision shape at
          landing_gear.feet_body_m[i], not links: every link costs stepSimulation time, and contacts on
          them are told apart by position, uamflight_sim.physics.world.World._classify)
      <side>_l1   q1 about body x at the arm pivot; the link runs along its -z (q = 0 is straight up)
        <side>_l2 q2 about l1's y at l1's tip
          <side>_l3  q3 about l2's x at l2's tip, with the end-effector sphere at its tip

This is exactly uamflight.model.arm's forward kinematics: p = Rx(q1) [(0,0,-L1) + Ry(q2) [(0,0,-L2) +
Rx(q3) (0,0,-L3)]], tested in tests/sim/test_world.py. URDF is used rather than createMultiBody because
its joint origins are unambiguously in the parent link frame and its inertia is taken as written
(loaded with URDF_USE_INERTIA_FROM_FILE).
"""

from __future__ import annotations

from dataclasses import dataclass

from uamflight.config.vehicle import VehicleConfig

#: Radius of the collision capsules of links 2 and 3 [m] (the tubes of the real arm).
LINK_RADIUS_M = 0.01

#: The joints' mechanical stops lie this far beyond the configured (software) limits [rad]. The app's
#: limits are in its own frame, which a joint zero error moves against the mechanics (up to ~5 deg seen,
#: notes/hardware-errors.md row 1f); stops exactly at the limits would make a goal near a limit
#: unreachable for any zero error towards it, which a real integrator's margin avoids. ASSUMPTION: the
#: margin (5.7 deg) is not documented for the authors' arms. The app never commands past its limits.
STOP_BEYOND_LIMIT_RAD = 0.1


@dataclass(frozen=True)
class SimVehicleParams:
    """The simulated vehicle after the scenario's mismatch knobs."""

    body_mass_kg: float
    inertia_diag_kg_m2: tuple[float, float, float]
    com_body_m: tuple[float, float, float]
    link_mass_scale: float


def _f(v: float) -> str:
    return repr(float(v))


def _xyz(v: tuple[float, float, float]) -> str:
    return " ".join(_f(c) for c in v)


def _inertial(mass: float, com: tuple[float, float, float], ixx: float, iyy: float, izz: float) -> str:
    return (
        f'<inertial><origin xyz="{_xyz(com)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
        f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>'
    )


def _rod_inertial(mass: float, length: float) -> str:
    """A thin rod along -z from the link origin: CoM at mid-length."""
    i_perp = max(mass * length * length / 12.0, 1e-7)
    i_axis = max(0.5 * mass * LINK_RADIUS_M**2, 1e-8)
    return _inertial(mass, (0.0, 0.0, -length / 2.0), i_perp, i_perp, i_axis)


def _capsule(length: float, radius: float) -> str:
    """A capsule along the link's -z, kept clear of both joints so it touches only the outside world."""
    body = max(length - 4.0 * radius, 1e-3)
    return (
        f'<collision><origin xyz="0 0 {_f(-length / 2.0)}" rpy="0 0 0"/>'
        f'<geometry><capsule radius="{_f(radius)}" length="{_f(body)}"/></geometry></collision>'
    )


def _sphere(center: tuple[float, float, float], radius: float) -> str:
    return (
        f'<collision><origin xyz="{_xyz(center)}" rpy="0 0 0"/>'
        f'<geometry><sphere radius="{_f(radius)}"/></geometry></collision>'
        f'<visual><origin xyz="{_xyz(center)}" rpy="0 0 0"/>'
        f'<geometry><sphere radius="{_f(radius)}"/></geometry></visual>'
    )


def _rod_visual(length: float) -> str:
    return (
        f'<visual><origin xyz="0 0 {_f(-length / 2.0)}" rpy="0 0 0"/>'
        f'<geometry><cylinder radius="{_f(LINK_RADIUS_M)}" length="{_f(length)}"/></geometry></visual>'
    )


def _revolute(
    name: str, parent: str, child: str, xyz: tuple[float, float, float], axis: str, lo: float, hi: float
) -> str:
    # Effort/velocity here are not used by PyBullet's motors (notes section 2); the servo model sets them.
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_xyz(xyz)}" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="{_f(lo - STOP_BEYOND_LIMIT_RAD)}" upper="{_f(hi + STOP_BEYOND_LIMIT_RAD)}" '
        'effort="100" velocity="100"/>'
        f'<dynamics damping="0" friction="0"/></joint>'
    )


def build_urdf(vehicle: VehicleConfig, params: SimVehicleParams) -> str:
    """The URDF text of the simulated vehicle."""
    feet = vehicle.landing_gear.feet_body_m
    b = vehicle.body
    ixx, iyy, izz = params.inertia_diag_kg_m2
    parts = ['<?xml version="1.0"?>', f'<robot name="{vehicle.name}">']
    r_foot = vehicle.landing_gear.foot_radius_m
    feet_xml = "".join(_sphere(p, r_foot) for p in feet)
    parts.append(
        '<link name="body">'
        + _inertial(params.body_mass_kg, params.com_body_m, ixx, iyy, izz)
        + f'<collision><geometry><box size="{_f(b.length_m)} {_f(b.width_m)} {_f(b.height_m)}"/></geometry>'
        + "</collision>"
        + f'<visual><geometry><box size="{_f(b.length_m)} {_f(b.width_m)} {_f(b.height_m)}"/>'
        + "</geometry></visual>"
        + feet_xml
        + "</link>"
    )
    for side, arm in vehicle.arms.items():
        L1, L2, L3 = arm.link_lengths_m
        m1, m2, m3 = (m * params.link_mass_scale for m in arm.link_masses_kg)
        ree = arm.end_effector_radius_m
        parts.append(f'<link name="{side}_l1">' + _rod_inertial(m1, L1) + _rod_visual(L1) + "</link>")
        parts.append(
            f'<link name="{side}_l2">'
            + _rod_inertial(m2, L2)
            + _capsule(L2, LINK_RADIUS_M)
            + _rod_visual(L2)
            + "</link>"
        )
        parts.append(
            f'<link name="{side}_l3">'
            + _rod_inertial(m3, L3)
            + _capsule(L3 - ree, LINK_RADIUS_M)
            + _rod_visual(L3)
            + _sphere((0.0, 0.0, -L3), ree)
            + "</link>"
        )
        lim = arm.limits
        parts.append(
            _revolute(
                f"{side}_q1", "body", f"{side}_l1", arm.pivot_body_m, "1 0 0", lim[0].min_rad, lim[0].max_rad
            )
        )
        parts.append(
            _revolute(
                f"{side}_q2",
                f"{side}_l1",
                f"{side}_l2",
                (0.0, 0.0, -L1),
                "0 1 0",
                lim[1].min_rad,
                lim[1].max_rad,
            )
        )
        parts.append(
            _revolute(
                f"{side}_q3",
                f"{side}_l2",
                f"{side}_l3",
                (0.0, 0.0, -L2),
                "1 0 0",
                lim[2].min_rad,
                lim[2].max_rad,
            )
        )
    parts.append("</robot>")
    return "\n".join(parts)
