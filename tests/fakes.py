"""In-memory fakes of the ports (`uamflight.ports`) on a `SimClock`, for unit tests of the mission.

`FakeWorld` owns the clock and a driver coroutine that steps time, as `sim/lockstep.py` does for the
PyBullet SITL: each step moves the fake vehicle and arms, advances the clock to the step's end (or to the
next timer due before it, so sleeps wake on time) and lets the woken tasks run until the loop is idle.
Behaviour is scripted and simple: a position setpoint is reached at `speed_m_s`, the take-off climbs and a
landing descends at fixed rates to a flat ground, commands are acknowledged at once, and any command can
be made to fail by putting an exception in `fail[name]`. Gyro, motor and arm samples stream only when
their rate is set.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import TypeVar

from uamflight.clock import SimClock
from uamflight.errors import FlightError, JointLimitError
from uamflight.model.frames import quat_mul
from uamflight.ports import (
    ArmSide,
    ArmsSample,
    FlightMode,
    GyroSample,
    JointState,
    MotorSample,
    Vec3,
    VehicleState,
)

T = TypeVar("T")

OFFBOARD_FRESH_S = 0.5  # PX4 (COM_OF_LOSS_T): offboard needs, and keeps needing, a setpoint this fresh


def _yaw_quat(yaw_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw_rad / 2.0), 0.0, 0.0, math.sin(yaw_rad / 2.0))


def _toward(p: Vec3, goal: Vec3, step_m: float) -> Vec3:
    d = math.dist(p, goal)
    if d <= step_m:
        return goal
    k = step_m / d
    return (p[0] + k * (goal[0] - p[0]), p[1] + k * (goal[1] - p[1]), p[2] + k * (goal[2] - p[2]))


class _Calls:
    """The command log, and the per-command failure injection shared by both fakes."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, str]] = []
        # command name -> the exception it raises (every call, until removed): fail["arm"] = FlightError(..)
        self.fail: dict[str, BaseException] = {}

    def _call(self, t_s: float, name: str) -> None:
        self.calls.append((t_s, name))
        exc = self.fail.get(name)
        if exc is not None:
            raise exc

    def called(self, name: str) -> list[float]:
        """The times `name` was called (whether it failed or not)."""
        return [t for t, n in self.calls if n == name]


class FakeFlight(_Calls):
    """ports.Flight: a point-mass vehicle that flies straight to its setpoint at `speed_m_s`."""

    def __init__(self, world: FakeWorld, home_ned_m: Vec3 = (0.0, 0.0, 0.0)) -> None:
        super().__init__()
        self._w = world
        self.pos_ned_m: Vec3 = home_ned_m
        self.vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
        self.yaw_rad = 0.0
        self.armed = False
        self.landed = True
        self.mode: FlightMode = "disarmed"
        self.healthy = True
        self.battery_remaining = 1.0
        self.ground_z_ned_m = home_ned_m[2]  # flat ground everywhere
        self.speed_m_s = 1.0  # toward an offboard setpoint
        self.level_bias_q = (1.0, 0.0, 0.0, 0.0)  # the estimate's attitude error, body frame (the IMU level)
        self.climb_m_s = 1.0  # take-off
        self.land_m_s = 0.5  # autopilot landing
        self.takeoff_ceiling_m: float | None = None  # a take-off that stalls this high above home
        self.setpoints: list[tuple[float, Vec3, float]] = []  # (t_s, pos_ned_m, yaw_rad) as sent
        self._target: Vec3 = home_ned_m
        self._target_yaw = 0.0
        self.gyro_hz: float | None = None
        self.motors_hz: float | None = None

    # --- the world's step ---------------------------------------------------------------------------------
    def step(self, t_s: float, dt_s: float) -> None:
        if self.mode == "offboard" and self.setpoints and t_s - self.setpoints[-1][0] > OFFBOARD_FRESH_S:
            self.mode = "failsafe"  # the offboard-loss failsafe: hold where it is
            self._target = self.pos_ned_m
        before = self.pos_ned_m
        if not self.armed or dt_s <= 0.0:
            self.vel_ned_m_s = (0.0, 0.0, 0.0)
            return
        speed = {"offboard": self.speed_m_s, "takeoff": self.climb_m_s, "land": self.land_m_s}.get(
            self.mode, 0.0
        )
        goal = self._target
        if self.mode == "land":
            goal = (before[0], before[1], self.ground_z_ned_m)
        p = _toward(before, goal, speed * dt_s)
        p = (p[0], p[1], min(p[2], self.ground_z_ned_m))  # the ground holds it up
        self.pos_ned_m = p
        self.vel_ned_m_s = ((p[0] - before[0]) / dt_s, (p[1] - before[1]) / dt_s, (p[2] - before[2]) / dt_s)
        if self.mode == "offboard":
            self.yaw_rad = self._target_yaw
        if self.mode == "takeoff" and p == goal:
            self.mode = "hold"
        on_ground = p[2] >= self.ground_z_ned_m - 1e-9
        if self.mode == "land" and on_ground:
            self.landed = True
        elif not on_ground:
            self.landed = False

    # --- ports.Flight ------------------------------------------------------------------------------------
    async def connect(self) -> None:
        self._call(self._w.clock.now(), "connect")
        await asyncio.sleep(0)

    async def arm(self) -> None:
        self._call(self._w.clock.now(), "arm")
        if not self.landed:
            raise FlightError("arming refused: not landed")
        self.armed, self.mode = True, "hold"
        self._target = self.pos_ned_m
        await asyncio.sleep(0)

    async def disarm(self) -> None:
        self._call(self._w.clock.now(), "disarm")
        if self.armed and not self.landed:
            raise FlightError("disarm refused: in the air")
        self.armed, self.mode = False, "disarmed"
        await asyncio.sleep(0)

    def _require_armed(self, what: str) -> None:
        if not self.armed:
            raise FlightError(f"{what} refused: not armed")

    async def takeoff(self, altitude_m: float) -> None:
        self._call(self._w.clock.now(), "takeoff")
        self._require_armed("takeoff")
        climb = altitude_m if self.takeoff_ceiling_m is None else min(altitude_m, self.takeoff_ceiling_m)
        p = self.pos_ned_m
        self._target = (p[0], p[1], self.ground_z_ned_m - climb)
        self.mode = "takeoff"
        await asyncio.sleep(0)

    async def start_offboard(self) -> None:
        now = self._w.clock.now()
        self._call(now, "start_offboard")
        self._require_armed("offboard")
        if not self.setpoints or now - self.setpoints[-1][0] > OFFBOARD_FRESH_S:
            raise FlightError("offboard refused: no setpoint within the last 0.5 s")
        self.mode = "offboard"
        self._target, self._target_yaw = self.setpoints[-1][1], self.setpoints[-1][2]
        await asyncio.sleep(0)

    async def stop_offboard(self) -> None:
        await self.hold()

    async def hold(self) -> None:
        self._call(self._w.clock.now(), "hold")
        self._require_armed("hold")
        self.mode, self._target = "hold", self.pos_ned_m
        await asyncio.sleep(0)

    async def land(self) -> None:
        self._call(self._w.clock.now(), "land")
        self._require_armed("land")
        self.mode = "land"
        await asyncio.sleep(0)

    async def kill(self) -> None:
        self._call(self._w.clock.now(), "kill")
        self.armed, self.mode = False, "disarmed"
        await asyncio.sleep(0)

    def set_position_ned(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        now = self._w.clock.now()
        self._call(now, "set_position_ned")
        self.setpoints.append((now, pos_ned_m, yaw_rad))
        if self.mode == "offboard":
            self._target, self._target_yaw = pos_ned_m, yaw_rad

    def set_velocity_ned(self, vel_ned_m_s: Vec3, yaw_rad: float) -> None:
        self._call(self._w.clock.now(), "set_velocity_ned")

    def state(self) -> VehicleState:
        return VehicleState(
            t_s=self._w.clock.now(),
            pos_ned_m=self.pos_ned_m,
            vel_ned_m_s=self.vel_ned_m_s,
            q_wxyz=quat_mul(_yaw_quat(self.yaw_rad), self.level_bias_q),
            armed=self.armed,
            landed=self.landed,
            mode=self.mode,
            battery_remaining=self.battery_remaining,
            healthy=self.healthy,
        )

    def put_in_air(self, pos_ned_m: Vec3, mode: FlightMode = "offboard") -> None:
        """Start a test in flight: armed, at `pos_ned_m`, holding there (offboard: on a fresh setpoint)."""
        self.pos_ned_m = self._target = pos_ned_m
        self.armed, self.landed, self.mode = True, False, mode
        if mode == "offboard":
            self.setpoints.append((self._w.clock.now(), pos_ned_m, self.yaw_rad))

    async def gyro(self) -> AsyncIterator[GyroSample]:
        """Zero body rates at `gyro_hz` (none when it is None: the stream ends at once)."""
        async for t in self._w.ticks(self.gyro_hz):
            yield GyroSample(t, 0.0, 0.0, 0.0)

    async def motors(self) -> AsyncIterator[MotorSample]:
        async for t in self._w.ticks(self.motors_hz):
            yield MotorSample(t, (0.5, 0.5, 0.5, 0.5))


class FakeArms(_Calls):
    """ports.Arms: each joint moves straight to its commanded angle at the commanded speed."""

    def __init__(self, world: FakeWorld, q0_rad: dict[ArmSide, Vec3]) -> None:
        super().__init__()
        self._w = world
        self.q_rad: dict[ArmSide, Vec3] = dict(q0_rad)
        self.qdot_rad_s: dict[ArmSide, Vec3] = {s: (0.0, 0.0, 0.0) for s in q0_rad}
        self.fault_flags: dict[ArmSide, tuple[int, int, int]] = {s: (0, 0, 0) for s in q0_rad}
        self._goal: dict[ArmSide, tuple[Vec3, float]] = {s: (q, 0.0) for s, q in q0_rad.items()}
        self.enabled = False
        self.stuck: set[ArmSide] = set()  # arms that accept commands but do not move
        self.sag_rad: dict[ArmSide, Vec3] = {}  # a loaded servo: it settles this far short of its command
        self.samples_hz: float | None = None

    def step(self, t_s: float, dt_s: float) -> None:
        if dt_s <= 0.0:
            return
        for side, (goal, speed) in self._goal.items():
            sag = self.sag_rad.get(side, (0.0, 0.0, 0.0))
            goal = (goal[0] - sag[0], goal[1] - sag[1], goal[2] - sag[2])
            q = self.q_rad[side]
            new = q if side in self.stuck or not self.enabled else _toward(q, goal, speed * dt_s)
            self.qdot_rad_s[side] = ((new[0] - q[0]) / dt_s, (new[1] - q[1]) / dt_s, (new[2] - q[2]) / dt_s)
            self.q_rad[side] = new

    async def enable(self) -> None:
        self._call(self._w.clock.now(), "enable")
        self.enabled = True
        await asyncio.sleep(0)

    async def disable(self) -> None:
        self._call(self._w.clock.now(), "disable")
        self.enabled = False
        await asyncio.sleep(0)

    def command(self, side: ArmSide, q_rad: Vec3, speed_rad_s: float) -> None:
        self._call(self._w.clock.now(), f"command.{side}")
        if not all(math.isfinite(v) for v in q_rad):
            raise JointLimitError(f"{side} command {q_rad} is not finite")
        self._goal[side] = (q_rad, speed_rad_s)

    def state(self, side: ArmSide) -> JointState:
        return JointState(
            side,
            self._w.clock.now(),
            self.q_rad[side],
            self.qdot_rad_s[side],
            fault_flags=self.fault_flags[side],
        )

    def sample(self) -> ArmsSample:
        return ArmsSample(self._w.clock.now(), self.state("right"), self.state("left"))

    async def samples(self) -> AsyncIterator[ArmsSample]:
        """Both arms at `samples_hz` (none when it is None: the stream ends at once)."""
        async for _ in self._w.ticks(self.samples_hz):
            yield self.sample()


@dataclass
class FakeWorld:
    """The SimClock, the fakes, and the driver that steps them (`run`, or `drive` around a coroutine)."""

    q0_rad: dict[ArmSide, Vec3]
    dt_s: float = 0.01
    clock: SimClock = field(default_factory=SimClock)

    def __post_init__(self) -> None:
        self.flight = FakeFlight(self)
        self.arms = FakeArms(self, self.q0_rad)

    async def ticks(self, rate_hz: float | None) -> AsyncIterator[float]:
        if rate_hz is None:
            return
        period = 1.0 / rate_hz
        t = self.clock.now()
        while True:
            t += period
            await self.clock.sleep_until(t)
            yield t

    async def _settle(self) -> None:
        """Let every task woken by the clock run until each waits again (the loop has nothing ready)."""
        loop = asyncio.get_running_loop()
        for _ in range(1000):
            await asyncio.sleep(0)
            if not getattr(loop, "_ready", None):
                return
        raise RuntimeError("the event loop never went idle: a task spins without waiting on the clock")

    async def run(self, until_s: float) -> None:
        """Step time to `until_s`, then close the clock (a sleeper still waiting gets SimEnded)."""
        clock = self.clock
        try:
            await self._settle()
            while clock.now() < until_s:
                t0 = clock.now()
                t1 = min(t0 + self.dt_s, until_s)
                due = clock.next_deadline()
                if due is not None:
                    t1 = min(t1, max(due, t0))
                self.flight.step(t1, t1 - t0)
                self.arms.step(t1, t1 - t0)
                clock.advance_to(t1)
                await self._settle()
        finally:
            clock.close()

    async def drive(self, coro: Awaitable[T], max_s: float = 600.0) -> T:
        """Run `coro` while the driver steps time; fail if it is not done within `max_s` of sim time."""
        async with asyncio.TaskGroup() as tg:
            driver = tg.create_task(self.run(self.clock.now() + max_s), name="fake.world")
            try:
                return await coro
            finally:
                driver.cancel()

    def run_until_complete(self, make: Callable[[], Awaitable[T]], max_s: float = 600.0) -> T:
        """`asyncio.run` of `make()` under the driver (the coroutine is created inside the loop)."""

        async def main() -> T:
            return await self.drive(make(), max_s)

        return asyncio.run(main())
