"""The PyBullet world: the vehicle built from the VehicleConfig, ground, roof, stepping, ground truth.

Frames are converted only through uamflight_sim.physics.frames (PyBullet world = north, west, up). The
per-step path
(`apply_wrench`, `step`, `base_state`) is scalar Python on purpose: small numpy arrays per step halve
the step rate (notes section 2, "cost per call").
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from uamflight.config.vehicle import ARM_SIDES, VehicleConfig
from uamflight.model.frames import matrix_to_quat
from uamflight_sim.physics import frames as pf
from uamflight_sim.physics.urdf import SimVehicleParams, build_urdf
from uamflight_sim.plant.poses import roof_frame_ned
from uamflight_sim.plant.roof_profile import grid
from uamflight_sim.scenario import RoofConfig, Scenario

GRAVITY_M_S2 = 9.81
#: Friction of every vehicle collision shape and of the ground; PyBullet multiplies the two sides'
#: coefficients (notes section 2), so the roof's own coefficient is the scenario's effective one.
VEHICLE_FRICTION = 1.0
GROUND_FRICTION = 1.0
SETTLE_S = 0.5
#: Half the side of the square ground [m]; the mission's geofence is a few metres.
GROUND_HALF_SIZE_M = 50.0


@dataclass(frozen=True, slots=True)
class Contact:
    """One contact point of the vehicle with the roof or the ground."""

    link: str  # 'right_ee', 'right_l2', 'left_ee', 'foot_0', 'body', ...
    other: str  # 'roof' or 'ground'
    point_ned_m: tuple[float, float, float]
    normal_force_n: float


@dataclass(frozen=True, slots=True)
class RoofPlane:
    """The true roof plane: upward unit normal (NED), incline and downhill heading."""

    present: bool
    normal_ned: tuple[float, float, float]
    point_ned_m: tuple[float, float, float]
    incline_deg: float
    heading_deg: float


def sim_params(vehicle: VehicleConfig, scenario: Scenario) -> SimVehicleParams:
    m = scenario.mismatch
    inertia = vehicle.inertia_kg_m2
    com = tuple(c + d for c, d in zip(vehicle.com_offset_body_m, m.com_offset_body_m, strict=True))
    return SimVehicleParams(
        body_mass_kg=vehicle.body_mass_kg * m.body_mass_scale,
        inertia_diag_kg_m2=(
            inertia[0][0] * m.inertia_scale,
            inertia[1][1] * m.inertia_scale,
            inertia[2][2] * m.inertia_scale,
        ),
        com_body_m=(float(com[0]), float(com[1]), float(com[2])),
        link_mass_scale=m.link_mass_scale,
    )


class World:
    """One PyBullet client holding the vehicle, the ground and the roof."""

    def __init__(self, vehicle: VehicleConfig, scenario: Scenario, gui: bool = False) -> None:
        self.vehicle = vehicle
        self.scenario = scenario
        self.params = sim_params(vehicle, scenario)
        self.dt_s = 1.0 / scenario.physics_hz
        self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        c = self.cid
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.dt_s,
            numSolverIterations=scenario.solver_iterations,
            solverResidualThreshold=1e-4,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        pb.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=c)
        # The ground is a wide, thick box rather than a GEOM_PLANE: an infinite plane's bounding box overlaps
        # every link's, so the narrow phase ran for each link at every step, even in flight (about a
        # fifth of stepSimulation in hover). The box's top face is z = 0.
        ground = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=(GROUND_HALF_SIZE_M, GROUND_HALF_SIZE_M, 0.5), physicsClientId=c
        )
        self.ground = pb.createMultiBody(0.0, ground, basePosition=(0.0, 0.0, -0.5), physicsClientId=c)
        pb.changeDynamics(self.ground, -1, lateralFriction=GROUND_FRICTION, physicsClientId=c)
        self.roof_id = self._make_roof(scenario.roof)
        self.body = self._load_vehicle()
        self._settle()

    # --- construction -------------------------------------------------------------------------
    def _make_roof(self, roof: RoofConfig) -> int | None:
        a, b, n = roof_frame_ned(roof)
        centre_top = np.asarray(roof.center_ned_m, dtype=float)
        self.roof_plane = RoofPlane(
            present=roof.present,
            normal_ned=(float(n[0]), float(n[1]), float(n[2])),
            point_ned_m=tuple(float(v) for v in centre_top),  # type: ignore[arg-type]
            incline_deg=roof.incline_deg,
            heading_deg=roof.heading_deg % 360.0,
        )
        if not roof.present:
            return None
        c = self.cid
        centre = centre_top - n * (roof.thickness_m / 2.0)
        # Box axes in the PyBullet world: columns a, b, n mapped through C = diag(1, -1, -1).
        C = np.diag([1.0, -1.0, -1.0])
        R = C @ np.column_stack([a, b, n])
        w, x, y, z = matrix_to_quat(R)
        half = [roof.size_m[0] / 2.0, roof.size_m[1] / 2.0, roof.thickness_m / 2.0]
        if roof.profile.kind != "flat":
            return self._make_profiled_roof(roof, centre_top, n, (x, y, z, w))
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.3, 0.2, 1.0], physicsClientId=c
        )
        pos = pf.ned_to_pb((float(centre[0]), float(centre[1]), float(centre[2])))
        rid = pb.createMultiBody(
            0.0, col, vis, basePosition=pos, baseOrientation=[x, y, z, w], physicsClientId=c
        )
        pb.changeDynamics(rid, -1, lateralFriction=roof.friction, physicsClientId=c)
        return int(rid)

    def _make_profiled_roof(
        self,
        roof: RoofConfig,
        centre_top: np.ndarray,
        n: np.ndarray,
        q_xyzw: tuple[float, float, float, float],
    ) -> int:
        """The roof surface as a heightfield on its mean plane (plant.roof_profile); local x y z = a b n."""
        c = self.cid
        n_a, n_b, d_a, d_b, data = grid(roof.profile, roof.size_m)
        col = pb.createCollisionShape(
            pb.GEOM_HEIGHTFIELD,
            meshScale=[d_a, d_b, 1.0],
            heightfieldData=data,
            numHeightfieldRows=n_a,
            numHeightfieldColumns=n_b,
            physicsClientId=c,
        )
        # PyBullet puts the middle of the sampled height range at the body origin: shift to the mean plane.
        mid = 0.5 * (max(data) + min(data))
        p = centre_top - n * mid
        rid = pb.createMultiBody(
            0.0,
            col,
            -1,
            basePosition=pf.ned_to_pb((float(p[0]), float(p[1]), float(p[2]))),
            baseOrientation=list(q_xyzw),
            physicsClientId=c,
        )
        pb.changeDynamics(rid, -1, lateralFriction=roof.friction, physicsClientId=c)
        pb.changeVisualShape(rid, -1, rgbaColor=[0.7, 0.3, 0.2, 1.0], physicsClientId=c)
        return int(rid)

    def _load_vehicle(self) -> int:
        c = self.cid
        text = build_urdf(self.vehicle, self.params)
        with tempfile.TemporaryDirectory(prefix="uamsim-") as tmp:
            path = Path(tmp) / "vehicle.urdf"
            path.write_text(text)
            start = self.scenario.start
            self.spawn_height_m = self._rest_height()
            pos = (start.position_ned_m[0], start.position_ned_m[1], -self.spawn_height_m)
            yaw = math.radians(start.yaw_deg)
            q = pf.quat_ned_to_pb(pf.yaw_quat_ned(yaw))
            body = pb.loadURDF(
                str(path), pf.ned_to_pb(pos), q, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c
            )
        # Damping in its own call on link -1: the damping setters reset the link index (notes trap 1).
        pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        self.link_index: dict[str, int] = {"body": -1}
        self.joint_index: dict[str, int] = {}
        for j in range(pb.getNumJoints(body, physicsClientId=c)):
            info = pb.getJointInfo(body, j, physicsClientId=c)
            self.link_index[info[12].decode()] = j
            if info[2] == pb.JOINT_REVOLUTE:
                self.joint_index[info[1].decode()] = j
        self.link_name = {v: k for k, v in self.link_index.items()}
        for j in self.link_index.values():  # friction per link, one call each (notes trap 1)
            pb.changeDynamics(body, j, lateralFriction=VEHICLE_FRICTION, physicsClientId=c)
        for j in self.link_index.values():
            pb.changeDynamics(body, j, jointDamping=0.0, physicsClientId=c)
        self.arm_joints = tuple(self.joint_index[f"{s}_q{i}"] for s in ARM_SIDES for i in (1, 2, 3))
        self.body = int(body)
        # loadURDF places the URDF root frame; place() sets the CoM (inertial) frame explicitly.
        self.place(pos, pf.yaw_quat_ned(yaw), {s: self.vehicle.arms[s].stowed_q_rad for s in ARM_SIDES})
        return int(body)

    def _rest_height(self) -> float:
        """Body-origin height [m] at which the lowest sphere of the level stowed vehicle touches z = 0."""
        from uamflight.model.arm import forward_kinematics

        lg = self.vehicle.landing_gear
        low = max(f[2] + lg.foot_radius_m for f in lg.feet_body_m)
        for arm in self.vehicle.arms.values():
            ee = forward_kinematics(arm.stowed_q_rad, arm)
            low = max(low, float(ee[2]) + arm.end_effector_radius_m)
        return low + 0.002

    def _settle(self) -> None:
        """Let the stowed vehicle come to rest on the ground with the servos holding (not sim time)."""
        c = self.cid
        for side in ARM_SIDES:
            for i, q in enumerate(self.vehicle.arms[side].stowed_q_rad):
                j = self.joint_index[f"{side}_q{i + 1}"]
                pb.setJointMotorControl2(
                    self.body, j, pb.POSITION_CONTROL, targetPosition=q, force=50.0, physicsClientId=c
                )
        for _ in range(int(SETTLE_S / self.dt_s)):
            pb.stepSimulation(physicsClientId=c)

    def place(
        self, origin_ned: pf.Vec3, q_ned: pf.QuatWXYZ, joints: dict[str, tuple[float, float, float]]
    ) -> None:
        """Teleport the vehicle at rest: body origin, attitude, arm joint angles (tests, benchmarks)."""
        c = self.cid
        n = math.sqrt(sum(v * v for v in q_ned))
        q_pb = pf.quat_ned_to_pb((q_ned[0] / n, q_ned[1] / n, q_ned[2] / n, q_ned[3] / n))
        cx, cy, cz = pf.rotate_pb(q_pb, self.params.com_body_m)
        ox, oy, oz = pf.ned_to_pb(origin_ned)
        # The base pose is the inertial (CoM) frame (notes section 2).
        pb.resetBasePositionAndOrientation(self.body, (ox + cx, oy + cy, oz + cz), q_pb, physicsClientId=c)
        pb.resetBaseVelocity(self.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=c)
        for side, q in joints.items():
            for i in range(3):
                pb.resetJointState(
                    self.body, self.joint_index[f"{side}_q{i + 1}"], q[i], 0.0, physicsClientId=c
                )

    # --- per step -----------------------------------------------------------------------------
    def apply_wrench(self, fx: float, fy: float, fz: float, mx: float, my: float, mz: float) -> None:
        """Body-FRD force and moment about the base CoM; cleared by PyBullet after each step (re-apply)."""
        c = self.cid
        pb.applyExternalForce(self.body, -1, (fx, fy, fz), (0.0, 0.0, 0.0), pb.LINK_FRAME, physicsClientId=c)
        pb.applyExternalTorque(self.body, -1, (mx, my, mz), pb.LINK_FRAME, physicsClientId=c)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.cid)

    def base_pose_pb(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """Base CoM position and orientation in the PyBullet world (raw, for the fast path)."""
        return pb.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)  # type: ignore[no-any-return]

    def base_velocity_pb(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """World-frame linear and angular velocity of the base CoM (PyBullet's convention)."""
        return pb.getBaseVelocity(self.body, physicsClientId=self.cid)  # type: ignore[no-any-return]

    def body_origin_ned(self, pos_pb: pf.Vec3, q_pb: pf.QuatXYZW) -> pf.Vec3:
        """The body origin (what mocap tracks) from the base CoM pose: origin = CoM - R com_body."""
        cx, cy, cz = pf.rotate_pb(q_pb, self.params.com_body_m)
        return pf.pb_to_ned((pos_pb[0] - cx, pos_pb[1] - cy, pos_pb[2] - cz))

    # --- ground truth -------------------------------------------------------------------------
    def contacts(self) -> list[Contact]:
        c = self.cid
        out: list[Contact] = []
        others = [(self.ground, "ground")]
        if self.roof_id is not None:
            others.append((self.roof_id, "roof"))
        for other_id, other in others:
            for cp in pb.getContactPoints(bodyA=self.body, bodyB=other_id, physicsClientId=c):
                out.append(Contact(self._classify(cp[3], cp[5]), other, pf.pb_to_ned(cp[5]), float(cp[9])))
        return out

    def touching_roof(self) -> tuple[int, ...]:
        """Link indices touching the roof now (cheap, for first-contact times)."""
        if self.roof_id is None:
            return ()
        pts = pb.getContactPoints(bodyA=self.body, bodyB=self.roof_id, physicsClientId=self.cid)
        return tuple(cp[3] for cp in pts)

    def touching_anything(self) -> tuple[int, ...]:
        """Link indices touching the roof or the ground now (one query, for the hardware contact state)."""
        return tuple(cp[3] for cp in pb.getContactPoints(bodyA=self.body, physicsClientId=self.cid))

    def _classify(self, link: int, point_pb: pf.Vec3) -> str:
        if link == -1:  # the base: the body box or one of the feet spheres (uamflight_sim.physics.urdf)
            pos, q = self.base_pose_pb()
            cx, cy, cz = self.params.com_body_m
            bx, by, bz = pf.rotate_pb_inv(
                q, (point_pb[0] - pos[0], point_pb[1] - pos[1], point_pb[2] - pos[2])
            )
            lg = self.vehicle.landing_gear
            for i, foot in enumerate(lg.feet_body_m):
                if math.dist((bx + cx, by + cy, bz + cz), foot) < lg.foot_radius_m * 1.5:
                    return f"foot_{i}"
            return "body"
        name = self.link_name.get(link, f"link_{link}")
        if name.endswith("_l3"):
            side = name[: -len("_l3")]
            arm = self.vehicle.arms[side]  # type: ignore[index]
            ls = pb.getLinkState(self.body, link, computeForwardKinematics=1, physicsClientId=self.cid)
            # Link frame origin is the elbow; the end-effector sphere sits at (0, 0, -L3) in it.
            tip = pf.rotate_pb(ls[5], (0.0, 0.0, -arm.link_lengths_m[2]))
            ex, ey, ez = (ls[4][0] + tip[0], ls[4][1] + tip[1], ls[4][2] + tip[2])
            d = math.dist((ex, ey, ez), point_pb)
            return f"{side}_ee" if d < arm.end_effector_radius_m * 1.5 else name
        return name

    def end_effector_ned(self, side: str) -> pf.Vec3:
        """World NED position of an end-effector sphere centre (ground truth for kinematics tests)."""
        arm = self.vehicle.arms[side]  # type: ignore[index]
        link = self.link_index[f"{side}_l3"]
        ls = pb.getLinkState(self.body, link, computeForwardKinematics=1, physicsClientId=self.cid)
        tip = pf.rotate_pb(ls[5], (0.0, 0.0, -arm.link_lengths_m[2]))
        return pf.pb_to_ned((ls[4][0] + tip[0], ls[4][1] + tip[1], ls[4][2] + tip[2]))

    def close(self) -> None:
        if self.cid >= 0 and pb.isConnected(self.cid):
            pb.disconnect(self.cid)
        self.cid = -1
