"""The arm motions the phases share, with the mission's own safety checks (limits, pivot separation)."""

from __future__ import annotations

from uamflight.config import ARM_SIDES, ArmSide, ProbingConfig, VehicleConfig
from uamflight.errors import JointLimitError, MissionAborted, UnreachableError
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.model import arm as kin
from uamflight.model.contact import contact_point_world
from uamflight.model.frames import quat_to_matrix
from uamflight.model.joint_trim import JointTrim
from uamflight.model.pipeline import probe_direction
from uamflight.ports import Arms, Vec3
from uamflight.reasons import Reason


class ArmMotion:
    """The arms port, the last commanded joints, and the kinematics of this vehicle's arms.

    Waits (`move_joints`) tick through `io`, so the vehicle stays alive while the arms move; `ee_world`
    reads the vehicle's pose from it.
    """

    def __init__(self, arms: Arms, vehicle: VehicleConfig, probing: ProbingConfig, io: VehicleIO) -> None:
        self.arms = arms
        self._vehicle = vehicle
        self._probing = probing
        self._io = io
        self.q_cmd: dict[ArmSide, Vec3] = {}

    async def enable(self) -> None:
        await self.arms.enable()

    def q_rad(self, side: ArmSide) -> Vec3:
        """The measured joints."""
        return self.arms.state(side).q_rad

    def q_target(self, side: ArmSide) -> Vec3:
        """Where the arm is going: the last command, or where it is before the first one."""
        return self.q_cmd.get(side, self.arms.state(side).q_rad)

    def stowed(self) -> dict[ArmSide, Vec3]:
        return {s: self._vehicle.arms[s].stowed_q_rad for s in ARM_SIDES}

    def check_joints(self, side: ArmSide, q: Vec3) -> None:
        """Never command outside the limits or the pivot-separation rule (DESIGN section 7)."""
        a = self._vehicle.arms[side]
        if not kin.within_limits(q, a):
            raise JointLimitError(
                f"{side} arm command {tuple(round(v, 3) for v in q)} outside its joint limits"
            )
        other: ArmSide = "left" if side == "right" else "right"
        q_other = self.q_target(other)
        q1_r, q1_l = (q[0], q_other[0]) if side == "right" else (q_other[0], q[0])
        if not kin.pivots_separated(q1_r, q1_l, self._vehicle.pivot_separation_min_rad):
            raise JointLimitError(f"{side} arm command breaks the pivot separation rule")

    def command(self, side: ArmSide, q: Vec3, speed_rad_s: float | None = None) -> None:
        self.check_joints(side, q)
        a = self._vehicle.arms[side]
        wanted = self._probing.arm_move_speed_rad_s if speed_rad_s is None else speed_rad_s
        speed = min(wanted, a.max_joint_speed_rad_s)
        self.arms.command(side, q, speed)
        self.q_cmd[side] = q

    def joints_at(self, targets: dict[ArmSide, Vec3], tol_rad: float) -> bool:
        for side, q in targets.items():
            actual = self.arms.state(side).q_rad
            if max(abs(a - b) for a, b in zip(actual, q, strict=True)) > tol_rad:
                return False
        return True

    async def move_joints(
        self, targets: dict[ArmSide, Vec3], timeout_s: float, tol_rad: float = 0.02
    ) -> None:
        """Move arms in joint space at their speed limits and wait until they are there.

        A joint that settles outside `tol_rad` (a loaded servo does) gets its command trimmed by the
        error its encoder still shows (`model.joint_trim`); `q_cmd` keeps the goal.
        """
        trims = {side: JointTrim(q, tol_rad) for side, q in targets.items()}
        for side, q in targets.items():
            self.command(side, q)
        async with self._io.clock.timeout(timeout_s):
            while not self.joints_at(targets, tol_rad):
                await self._io.tick()
                now = self._io.clock.now()
                for side, trim in trims.items():
                    trimmed = trim.update(now, self.arms.state(side).q_rad)
                    if trimmed is not None:
                        self._send_trimmed(side, trimmed)

    def _send_trimmed(self, side: ArmSide, q: Vec3) -> None:
        """A trimmed command, inside the joint limits; the goal stays the commanded one."""
        goal = self.q_cmd[side]
        try:
            self.command(side, kin.clamp_to_limits(q, self._vehicle.arms[side]))
        except JointLimitError:
            return  # the trim would break the pivot separation rule: the goal stays as sent
        self.q_cmd[side] = goal

    async def move_ee(self, side: ArmSide, p_body_m: Vec3, timeout_s: float) -> None:
        """Move one end-effector to a body point (joint space, `move_joints`); unreachable: abort."""
        q = self.ik(side, p_body_m)
        if q is None:
            raise MissionAborted(
                Reason.ARM_UNREACHABLE, f"{side} end-effector target {p_body_m} is unreachable"
            )
        await self.move_joints({side: q}, timeout_s)

    def ik(self, side: ArmSide, p_body_m: Vec3) -> Vec3 | None:
        a = self._vehicle.arms[side]
        try:
            q = kin.inverse_kinematics(p_body_m, a, q_near=self.q_target(side))
        except UnreachableError:
            return None
        return (float(q[0]), float(q[1]), float(q[2]))

    def ee_body(self, side: ArmSide) -> Vec3:
        p = kin.forward_kinematics(self.arms.state(side).q_rad, self._vehicle.arms[side])
        return (float(p[0]), float(p[1]), float(p[2]))

    def probe_direction(self, side: ArmSide) -> Vec3:
        """Unit probing direction for one arm: the configured one, mirrored in y for the left arm."""
        return probe_direction(self._probing, side)

    def ee_world(self, side: ArmSide) -> Vec3:
        """The end-effector in the world, NED (measured joints, the latest pose)."""
        st = self._io.flight.state()
        p = contact_point_world(
            st.pos_ned_m, quat_to_matrix(self._io.attitude(st.q_wxyz)), self.ee_body(side)
        )
        return (float(p[0]), float(p[1]), float(p[2]))

    def pivot_body_m(self, side: ArmSide) -> Vec3:
        return self._vehicle.arms[side].pivot_body_m

    def ee_reach_limit_m(self, side: ArmSide) -> float:
        return self._vehicle.arms[side].reach_m - self._probing.workspace_margin_m
