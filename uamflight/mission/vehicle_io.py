"""The mission's hold on the vehicle: the control tick (heartbeat, abort, mode, health), goto and wait."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import TypeVar

from uamflight.config.mission import BatteryConfig
from uamflight.errors import LinkError, MissionAborted
from uamflight.mission.guidance import Guidance
from uamflight.model.frames import Quat, matrix_to_euler, quat_to_matrix, remove_level
from uamflight.ports import FAULT_LOST, ArmsSample, Clock, Flight, Vec3
from uamflight.reasons import Reason

TICK_S = 0.02  # 50 Hz: the mission's control tick (probing advance, waits)
T = TypeVar("T")


@dataclass
class TickChecks:
    """What every tick checks besides the operator abort; changed only through its named transitions."""

    offboard: bool = False  # the autopilot must stay in offboard
    health: bool = True  # battery and servo bus

    def offboard_started(self) -> None:
        self.offboard = True

    def leaving_offboard(self) -> None:
        """Before a landing the mission commands itself: the autopilot leaves offboard on purpose."""
        self.offboard = False

    def safe_ending(self) -> None:
        # The safe ending is already bringing the vehicle down: a second abort would stop it half way.
        self.offboard = False
        self.health = False


@dataclass
class VehicleIO:
    """Flight + guidance on the mission clock: what a phase needs to move the vehicle and stay alive."""

    flight: Flight
    clock: Clock
    guidance: Guidance
    battery: BatteryConfig
    arms_sample: Callable[[], ArmsSample | None]  # the latest joint sample (its fault flags: servo health)
    checks: TickChecks = field(default_factory=TickChecks)
    abort_request: asyncio.Event = field(default_factory=asyncio.Event)
    home_ned_m: Vec3 = (0.0, 0.0, 0.0)  # where it took off: the only ground known to be flat
    level_q: Quat = (1.0, 0.0, 0.0, 0.0)  # the estimate's level bias, body frame (measured on the pad)

    def attitude(self, q_wxyz: Quat) -> Quat:
        """An attitude estimate with the measured level bias taken out (q_est = q_true * level_q)."""
        return remove_level(q_wxyz, self.level_q)

    def yaw_rad(self) -> float:
        return matrix_to_euler(quat_to_matrix(self.flight.state().q_wxyz))[2]

    def in_air(self) -> bool:
        st = self.flight.state()
        return st.armed and not st.landed

    async def tick(self) -> None:
        """One tick: heartbeat, honour an operator abort, watch the mode, sleep on the mission clock."""
        if self.abort_request.is_set():
            raise MissionAborted(Reason.OPERATOR_ABORT, "abort requested by the operator")
        if self.checks.health:
            self.check_health()
        if self.checks.offboard:
            mode = self.flight.state().mode
            if mode != "offboard":
                self.checks.leaving_offboard()
                raise LinkError(f"the autopilot left offboard (now '{mode}')")
        self.guidance.beat()
        await self.clock.sleep(TICK_S)

    def check_health(self) -> None:
        """Battery and servo bus, every tick: a low battery flies home, a lost servo runs the failsafe."""
        st = self.flight.state()
        low = self.battery.min_remaining
        remaining = st.battery_remaining
        if low > 0.0 and math.isfinite(remaining) and 0.0 <= remaining < low:  # NaN / -1: not reported
            raise MissionAborted(
                Reason.LOW_BATTERY,
                f"battery at {remaining:.0%} ({st.battery_v:.1f} V), below {low:.0%}: flying home",
            )
        arms = self.arms_sample()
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

    async def alive_while(self, command: Awaitable[T]) -> T:
        """Await an autopilot command with the heartbeat going: the mission is waiting, not stuck. On a
        lossy link a command waits seconds for its ACK (resent, `command_retries`); without beats the
        setpoint stream stopped after HEARTBEAT_STALE_S and PX4 turned the offboard switch down for want
        of a fresh setpoint (found by the companion campaign's 30 % loss case). The wait is bounded by the
        command's own timeouts and the phase's."""
        with self.guidance.awaiting_autopilot():
            return await command

    async def wait(self, dt_s: float) -> None:
        """Wait on the mission clock while staying alive (heartbeat, abort, mode checks)."""
        until = self.clock.now() + dt_s
        while self.clock.now() < until - 1e-9:
            await self.tick()
