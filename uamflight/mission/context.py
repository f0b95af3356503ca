"""What every phase works with, and the arm motions they share (with the mission's own safety checks)."""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field

import numpy as np

from uamflight.config import ARM_SIDES, ArmSide, MissionConfig, VehicleConfig
from uamflight.errors import JointLimitError, LinkError, MissionAborted, UnreachableError
from uamflight.mission.guidance import Guidance
from uamflight.mission.pipeline import Pipeline
from uamflight.mission.result import MissionResult
from uamflight.model import arm as kin
from uamflight.model.contact import contact_point_world
from uamflight.model.frames import matrix_to_euler, quat_to_matrix
from uamflight.model.pipeline import probe_direction
from uamflight.ports import FAULT_LOST, Arms, Clock, Flight, Vec3
from uamflight.reasons import Reason

TICK_S = 0.02  # 50 Hz: the mission's control tick (probing advance, waits)


@dataclass
class Ctx:
    flight: Flight
    arms: Arms
    clock: Clock
    vehicle: VehicleConfig
    cfg: MissionConfig
    guidance: Guidance
    pipeline: Pipeline
    result: MissionResult
    home_ned_m: Vec3 = (0.0, 0.0, 0.0)
    confirm: asyncio.Event = field(default_factory=asyncio.Event)
    abort_request: asyncio.Event = field(default_factory=asyncio.Event)
    q_cmd: dict[ArmSide, Vec3] = field(default_factory=dict)
    expect_offboard: bool = False
    # Off in the safe ending: it is already bringing the vehicle down, a second abort would stop it half way.
    health_checks: bool = True

    # --- vehicle -----------------------------------------------------------------------------------
    def yaw_rad(self) -> float:
        return matrix_to_euler(quat_to_matrix(self.flight.state().q_wxyz))[2]

    def in_air(self) -> bool:
        st = self.flight.state()
        return st.armed and not st.landed

    async def tick(self) -> None:
        """One tick: heartbeat, honour an operator abort, watch the mode, sleep on the mission clock."""
        if self.abort_request.is_set():
            raise MissionAborted(Reason.OPERATOR_ABORT, "abort requested by the operator")
        if self.health_checks:
            self._check_health()
        if self.expect_offboard:
            mode = self.flight.state().mode
            if mode != "offboard":
                self.expect_offboard = False
                raise LinkError(f"the autopilot left offboard (now '{mode}')")
        self.guidance.beat()
        await self.clock.sleep(TICK_S)

    def _check_health(self) -> None:
        """Battery and servo bus, every tick: a low battery flies home, a lost servo runs the failsafe."""
        st = self.flight.state()
        low = self.cfg.battery.min_remaining
        remaining = st.battery_remaining
        if low > 0.0 and math.isfinite(remaining) and 0.0 <= remaining < low:  # NaN / -1: not reported
            raise MissionAborted(
                Reason.LOW_BATTERY,
                f"battery at {remaining:.0%} ({st.battery_v:.1f} V), below {low:.0%}: flying home",
            )
        arms = self.pipeline.last_arms
        if arms is not None:
            lost = [f"{js.side} q{k + 1}" for js in (arms.right, arms.left) for k in range(3)
                    if js.fault_flags[k] & FAULT_LOST]  # fmt: skip
            if lost:  # the same reason as a command refused with ServoLost: the configured failsafe
                raise MissionAborted(Reason.SERVO_LOST, f"servo bus: {', '.join(lost)} not answering")

    async def goto(
        self,
        pos_ned_m: Vec3,
        yaw_rad: float | None,
        tol_m: float,
        timeout_s: float,
        speed_m_s: float | None = None,
    ) -> None:
        """Fly to a point and wait there (TimeoutError on the mission clock if it is not reached)."""
        self.guidance.set_goal(pos_ned_m, yaw_rad, speed_m_s)
        async with self.clock.timeout(timeout_s):
            while not self.guidance.at_goal(tol_m):
                await self.tick()

    async def wait(self, dt_s: float) -> None:
        """Wait on the mission clock while staying alive (heartbeat, abort, mode checks)."""
        until = self.clock.now() + dt_s
        while self.clock.now() < until - 1e-9:
            await self.tick()

    # --- arms --------------------------------------------------------------------------------------
    def check_joints(self, side: ArmSide, q: Vec3) -> None:
        """Never command outside the limits or the pivot-separation rule (DESIGN section 7)."""
        a = self.vehicle.arms[side]
        if not kin.within_limits(q, a):
            raise JointLimitError(
                f"{side} arm command {tuple(round(v, 3) for v in q)} outside its joint limits"
            )
        other: ArmSide = "left" if side == "right" else "right"
        q_other = self.q_cmd.get(other, self.arms.state(other).q_rad)
        q1_r, q1_l = (q[0], q_other[0]) if side == "right" else (q_other[0], q[0])
        if not kin.pivots_separated(q1_r, q1_l, self.vehicle.pivot_separation_min_rad):
            raise JointLimitError(f"{side} arm command breaks the pivot separation rule")

    def command(self, side: ArmSide, q: Vec3, speed_rad_s: float | None = None) -> None:
        self.check_joints(side, q)
        a = self.vehicle.arms[side]
        speed = a.max_joint_speed_rad_s if speed_rad_s is None else min(speed_rad_s, a.max_joint_speed_rad_s)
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
        """Move arms in joint space at their speed limits and wait until they are there."""
        for side, q in targets.items():
            self.command(side, q)
        async with self.clock.timeout(timeout_s):
            while not self.joints_at(targets, tol_rad):
                await self.tick()

    def ik(self, side: ArmSide, p_body_m: Vec3) -> Vec3 | None:
        a = self.vehicle.arms[side]
        near = self.q_cmd.get(side, self.arms.state(side).q_rad)
        try:
            q = kin.inverse_kinematics(p_body_m, a, q_near=near)
        except UnreachableError:
            return None
        return (float(q[0]), float(q[1]), float(q[2]))

    def ee_body(self, side: ArmSide) -> Vec3:
        p = kin.forward_kinematics(self.arms.state(side).q_rad, self.vehicle.arms[side])
        return (float(p[0]), float(p[1]), float(p[2]))

    def probe_direction(self, side: ArmSide) -> Vec3:
        """Unit probing direction for one arm: the configured one, mirrored in y for the left arm."""
        return probe_direction(self.cfg.probing, side)

    def ee_world(self, side: ArmSide) -> Vec3:
        """The end-effector in the world, NED (measured joints, the latest pose)."""
        st = self.flight.state()
        p = contact_point_world(st.pos_ned_m, quat_to_matrix(st.q_wxyz), self.ee_body(side))
        return (float(p[0]), float(p[1]), float(p[2]))

    def ee_reach_limit_m(self, side: ArmSide) -> float:
        return self.vehicle.arms[side].reach_m - self.cfg.probing.workspace_margin_m


def sides_other_than(side: ArmSide) -> list[ArmSide]:
    return [s for s in ARM_SIDES if s != side]


def unit(v: Vec3) -> Vec3:
    n = float(np.linalg.norm(v))
    return (v[0] / n, v[1] / n, v[2] / n)
