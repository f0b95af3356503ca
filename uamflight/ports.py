"""The interfaces the mission needs from the world (DESIGN.md section 5): Clock, Flight, Arms.

The mission imports only this module to reach the world; backends implement it. Samples are small
frozen dataclasses of plain floats, cheap to create at IMU rate. Frames: world NED, body FRD; SI units.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass, field
from typing import Literal, Protocol

ArmSide = Literal["right", "left"]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class GyroSample:
    """Body angular velocity, FRD [rad/s], stamped on the Clock [s]."""

    t_s: float
    wx_rad_s: float
    wy_rad_s: float
    wz_rad_s: float


@dataclass(frozen=True, slots=True)
class MotorSample:
    """Normalized motor commands (PX4 actuator_motors, 0..1) in rotor order, stamped on the Clock [s]."""

    t_s: float
    u: tuple[float, ...]


# --- JointState.fault_flags: one int of bits per joint ------------------------------------------------------
# Bits 0-7 are the servo's own error byte, in the Feetech STS layout (its status packet and register 65);
# a backend for another servo maps its faults onto them. The mission acts on FAULT_LOST only.
FAULT_VOLTAGE = 0x01  # input voltage outside the servo's limits
FAULT_ANGLE = 0x02  # the goal is outside the servo's angle limits
FAULT_OVERHEAT = 0x04
FAULT_OVERCURRENT = 0x08
FAULT_OVERLOAD = 0x20  # load above the servo's overload torque for too long
# Set by the backend: the servo did not answer (that cycle, or ever since it was latched lost); the joint's
# q_rad is then its last known angle (NaN before the first) and qdot_rad_s 0.
FAULT_LOST = 0x100


@dataclass(frozen=True, slots=True)
class JointState:
    """One arm's three joints (q1 pivot, q2 out of plane, q3 elbow) from one bus cycle.

    `fault_flags` holds the FAULT_* bits of each joint (above). `current_a` is the motor current with the
    sign of the joint's torque (the backend turns a servo's own sense of rotation into the joint's).
    """

    side: ArmSide
    t_s: float
    q_rad: Vec3
    qdot_rad_s: Vec3
    current_a: Vec3 = (0.0, 0.0, 0.0)
    temperature_c: Vec3 = (25.0, 25.0, 25.0)
    fault_flags: tuple[int, int, int] = (0, 0, 0)


@dataclass(frozen=True, slots=True)
class ArmsSample:
    """Both arms, read in one bus transaction."""

    t_s: float
    right: JointState
    left: JointState

    def side(self, side: ArmSide) -> JointState:
        return self.right if side == "right" else self.left


FlightMode = Literal["disarmed", "takeoff", "hold", "offboard", "land", "failsafe", "unknown"]


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Latest autopilot estimate. `t_s` is when it was measured, on the Clock."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: tuple[float, float, float, float]
    armed: bool
    landed: bool
    mode: FlightMode
    battery_v: float = 25.2
    battery_remaining: float = 1.0
    healthy: bool = True
    extra: dict[str, float] = field(default_factory=dict)


class TimerHandle(Protocol):
    def cancel(self) -> None: ...


class Clock(Protocol):
    """The one source of time. Real: the event loop's monotonic clock. SITL: physics time."""

    def now(self) -> float: ...

    async def sleep(self, dt_s: float) -> None: ...

    async def sleep_until(self, t_s: float) -> None: ...

    def call_at(self, t_s: float, callback: Callable[[], None]) -> TimerHandle: ...

    def timeout(self, dt_s: float) -> AbstractAsyncContextManager[None]:
        """Like `asyncio.timeout`, on this clock: raises TimeoutError when `dt_s` passes."""
        ...


class Flight(Protocol):
    """The autopilot. Every command awaits its acknowledgement or raises `FlightError` in a timeout."""

    async def connect(self) -> None: ...

    async def arm(self) -> None: ...

    async def disarm(self) -> None: ...

    async def takeoff(self, altitude_m: float) -> None:
        """Command a take-off to `altitude_m` above home; returns once the autopilot accepted it."""
        ...

    async def start_offboard(self) -> None: ...

    async def stop_offboard(self) -> None: ...

    async def hold(self) -> None: ...

    async def land(self) -> None: ...

    async def kill(self) -> None:
        """Motors off at once, in the air too. Only on an explicit operator command."""
        ...

    def set_position_ned(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        """Replace the offboard setpoint; streamed by the backend while the mission refreshes it."""
        ...

    def set_velocity_ned(self, vel_ned_m_s: Vec3, yaw_rad: float) -> None: ...

    def state(self) -> VehicleState: ...

    def gyro(self) -> AsyncIterator[GyroSample]:
        """Every body-rate sample in order; one consumer (the observer task)."""
        ...

    def motors(self) -> AsyncIterator[MotorSample]:
        """Every motor-command sample in order, on the same clock as `gyro`."""
        ...


class Arms(Protocol):
    """Both 3-DoF arms on one servo bus."""

    async def enable(self) -> None: ...

    async def disable(self) -> None: ...

    def command(self, side: ArmSide, q_rad: Vec3, speed_rad_s: float) -> None:
        """Move one arm's joints toward q_rad at most at speed_rad_s.

        Raises `JointLimitError` (nothing is sent) outside the limits or the pivot-separation rule.
        """
        ...

    def state(self, side: ArmSide) -> JointState: ...

    def samples(self) -> AsyncIterator[ArmsSample]:
        """Both arms per bus cycle, in order; one consumer."""
        ...
