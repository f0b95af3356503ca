"""Flight + Arms + Clock over the in-process PyBullet world, lockstep on sim time (DESIGN.md section 5).

`SimBackend.run()` is the physics task: it steps the world, publishes the samples of that step,
advances the SimClock (waking every sleeper that is due) and yields to the event loop once per step, so
the app sees exactly the time the physics has reached. The mission, observer and arms tasks never
read a wall clock. This is the only app module that imports the `sim` package.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Awaitable
from dataclasses import dataclass, field
from typing import TypeVar

from uamflight.clock import SimClock
from uamflight.config.vehicle import VehicleConfig
from uamflight.errors import FlightError, JointLimitError, ServoLost
from uamflight.model.arm import pivots_separated, within_limits
from uamflight.ports import (
    FAULT_LOST,
    ArmSide,
    ArmsSample,
    FlightMode,
    GyroSample,
    JointState,
    MotorSample,
    Vec3,
    VehicleState,
)
from uamflight_sim.inprocess.bus_faults import BusFaults, battery
from uamflight_sim.inprocess.lockstep import Lockstep, check_speed
from uamflight_sim.physics.world import Contact, RoofPlane
from uamflight_sim.px4.modes import Mode
from uamflight_sim.scenario import Scenario
from uamflight_sim.system import SimulatedSystem

T = TypeVar("T")
#: PX4 refuses to enter offboard unless a setpoint arrived within this time (COM_OF_LOSS_T).
OFFBOARD_FRESH_S = 0.5
#: The simulated PX4's modes in the port's vocabulary (as backends.mavsdk.streams.px4_mode maps PX4's).
FLIGHT_MODE: dict[Mode, FlightMode] = {
    "disarmed": "disarmed",
    "takeoff": "takeoff",
    "hold": "hold",
    "offboard": "offboard",
    "failsafe": "failsafe",
    "land": "land",
}


@dataclass(frozen=True)
class GroundTruth:
    """What really happened, for tests and the campaign scorer (never given to the mission)."""

    t_s: float
    pos_ned_m: Vec3
    q_wxyz: tuple[float, float, float, float]
    vel_ned_m_s: Vec3
    rates_body_rad_s: Vec3
    contacts: list[Contact]
    roof: RoofPlane
    first_contact_s: dict[str, float] = field(default_factory=dict)
    joints_rad: dict[str, Vec3] = field(default_factory=dict)


class SimFlight:
    """ports.Flight over the simulated PX4-like autopilot."""

    def __init__(self, backend: SimBackend) -> None:
        self._b = backend
        self._ap = backend.core.ap
        self.gyro_topic = backend.lockstep.gyro
        self.motor_topic = backend.lockstep.motors
        bat = backend.scenario.faults.battery
        self._battery = None if bat.drain_start_s is None else bat  # a draining battery (fault injection)

    def _now(self) -> float:
        return self._b.clock.now()

    async def connect(self) -> None:
        await asyncio.sleep(0)

    async def arm(self) -> None:
        if not self._ap.landed:
            raise FlightError("arming refused: not landed")
        if not self._ap.armed:
            self._ap.arm(self._now())
        await asyncio.sleep(0)

    async def disarm(self) -> None:
        if self._ap.armed and not self._ap.landed:
            raise FlightError("disarm refused: in the air (not landed)")
        self._ap.disarm()
        await asyncio.sleep(0)

    def _require_armed(self, what: str) -> None:
        if not self._ap.armed:
            raise FlightError(f"{what} refused: not armed")

    async def takeoff(self, altitude_m: float) -> None:
        self._require_armed("takeoff")
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= 100.0):
            raise FlightError(f"takeoff refused: altitude {altitude_m!r} m")
        self._ap.takeoff(self._now(), altitude_m)
        await asyncio.sleep(0)

    async def start_offboard(self) -> None:
        self._require_armed("offboard")
        if self._now() - self._ap.sp_t > OFFBOARD_FRESH_S:
            raise FlightError("offboard refused: no setpoint within the last 0.5 s")
        self._ap.start_offboard(self._now())
        await asyncio.sleep(0)

    async def stop_offboard(self) -> None:
        await self.hold()

    async def hold(self) -> None:
        self._require_armed("hold")
        self._ap.hold(self._now())
        await asyncio.sleep(0)

    async def land(self) -> None:
        self._require_armed("land")
        self._ap.land(self._now())
        await asyncio.sleep(0)

    async def kill(self) -> None:
        self._ap.disarm()
        await asyncio.sleep(0)

    def _setpoint(self, kind: str, v: Vec3, yaw_rad: float) -> None:
        vals = (float(v[0]), float(v[1]), float(v[2]), float(yaw_rad))
        if not all(math.isfinite(x) for x in vals):
            raise FlightError(f"{kind} setpoint must be finite, got {v!r}, yaw {yaw_rad!r}")
        self._ap.set_setpoint(self._now(), kind, vals[:3], vals[3])

    def set_position_ned(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        self._setpoint("position", pos_ned_m, yaw_rad)

    def set_velocity_ned(self, vel_ned_m_s: Vec3, yaw_rad: float) -> None:
        self._setpoint("velocity", vel_ned_m_s, yaw_rad)

    def state(self) -> VehicleState:
        ap = self._ap
        t = self._b.core.est_t_s
        volts, remaining = (25.2, 1.0) if self._battery is None else battery(self._battery, t)
        return VehicleState(
            t_s=t,
            pos_ned_m=ap.pos,
            vel_ned_m_s=ap.vel,
            q_wxyz=ap.q,
            armed=ap.armed,
            landed=ap.landed,
            mode=FLIGHT_MODE[ap.mode],
            battery_v=volts,
            battery_remaining=remaining,
            extra={"thrust_sp": ap.thrust_sp},
        )

    def gyro(self) -> AsyncIterator[GyroSample]:
        return self.gyro_topic.subscribe()

    def motors(self) -> AsyncIterator[MotorSample]:
        return self.motor_topic.subscribe()


class SimArms:
    """ports.Arms over the simulated servos; commands are checked before they reach a servo."""

    def __init__(self, backend: SimBackend) -> None:
        self._b = backend
        self._servos = backend.core.servos
        self._vehicle = backend.vehicle
        self._lockstep = backend.lockstep
        self.topic = backend.lockstep.arms
        # Servo-bus faults, emulated as FeetechArms reports them (None: a perfect bus, the default path).
        f = backend.scenario.faults.servo_bus
        faulty = f.timeout_rate > 0.0 or f.corrupt_rate > 0.0 or f.dead_servo_id is not None
        v = backend.vehicle
        self.servo_ids = tuple(s.id for side in ("right", "left") for s in v.arms[side].servos)
        self.bus_faults = BusFaults(f, self.servo_ids, backend.core.rng_seed) if faulty else None
        self.lost_servo_ids: set[int] = set()
        self._faulty_latest: ArmsSample | None = None

    async def enable(self) -> None:
        self._servos.set_enabled(0, True)
        self._servos.set_enabled(3, True)
        await asyncio.sleep(0)

    async def disable(self) -> None:
        self._servos.set_enabled(0, False)
        self._servos.set_enabled(3, False)
        await asyncio.sleep(0)

    def command(self, side: ArmSide, q_rad: Vec3, speed_rad_s: float) -> None:
        if self.lost_servo_ids:  # as FeetechArms: a lost servo is latched, the arms refuse commands
            raise ServoLost(tuple(sorted(self.lost_servo_ids)), "hold")
        arm = self._vehicle.arms[side]
        q = tuple(float(v) for v in q_rad)
        if len(q) != 3 or not all(math.isfinite(v) for v in q):
            raise JointLimitError(f"{side}: joint targets must be three finite numbers, got {q_rad!r}")
        if not (math.isfinite(speed_rad_s) and speed_rad_s > 0.0):
            raise JointLimitError(f"{side}: speed must be positive, got {speed_rad_s!r}")
        if not within_limits(q, arm):
            raise JointLimitError(f"{side}: {q} rad is outside the joint limits")
        first, other = (0, 3) if side == "right" else (3, 0)
        latest = self._lockstep.latest_arms
        other_q1 = (
            self._servos.target[other],
            latest.left.q_rad[0] if side == "right" else latest.right.q_rad[0],
        )
        sep = self._vehicle.pivot_separation_min_rad
        for oq in other_q1:
            pair = (q[0], oq) if side == "right" else (oq, q[0])
            if not pivots_separated(pair[0], pair[1], sep):
                raise JointLimitError(
                    f"{side}: q1 {q[0]:.3f} rad is within {sep} rad of the other pivot ({oq:.3f})"
                )
        self._servos.command(first, (q[0], q[1], q[2]), speed_rad_s)

    def state(self, side: ArmSide) -> JointState:
        if self._faulty_latest is not None:
            return self._faulty_latest.side(side)
        return self._lockstep.latest_arms.side(side)

    def samples(self) -> AsyncIterator[ArmsSample]:
        if self.bus_faults is None:
            return self.topic.subscribe()
        return self._faulty_samples()

    async def _faulty_samples(self) -> AsyncIterator[ArmsSample]:
        """Each bus cycle through the fault model: a cycle that failed after its retries latches its servo
        as lost; from then on that servo's joint reads its last known angle with the FAULT_LOST flag."""
        bus = self.bus_faults
        assert bus is not None
        async for s in self.topic.subscribe():
            fate = bus.cycle(s.t_s)
            if fate is not None:
                self.lost_servo_ids.add(fate[1])
            if self.lost_servo_ids:
                s = self._mark_lost(s)
            self._faulty_latest = s
            yield s

    def _mark_lost(self, s: ArmsSample) -> ArmsSample:
        prev = self._faulty_latest
        sides = []
        for n, js in enumerate((s.right, s.left)):
            q, qd, flags = list(js.q_rad), list(js.qdot_rad_s), list(js.fault_flags)
            for k in range(3):
                if self.servo_ids[3 * n + k] in self.lost_servo_ids:
                    if prev is not None:
                        q[k] = (prev.right, prev.left)[n].q_rad[k]
                    qd[k] = 0.0
                    flags[k] |= FAULT_LOST
            sides.append(
                JointState(
                    js.side,
                    js.t_s,
                    (q[0], q[1], q[2]),
                    (qd[0], qd[1], qd[2]),
                    js.current_a,
                    js.temperature_c,
                    (flags[0], flags[1], flags[2]),
                )
            )
        return ArmsSample(s.t_s, sides[0], sides[1])


class SimBackend:
    def __init__(
        self,
        vehicle: VehicleConfig,
        scenario: Scenario,
        seed: int | None = None,
        gui: bool = False,
        speed: float | None = None,
    ) -> None:
        check_speed(speed)  # before the world opens
        self.vehicle = vehicle
        self.scenario = scenario
        self.core = SimulatedSystem(vehicle, scenario, seed=seed, gui=gui)
        self.clock = SimClock()
        self.lockstep = Lockstep(self.core, self.clock, speed=speed)
        self.flight = SimFlight(self)
        self.arms = SimArms(self)

    async def run(self) -> None:
        """The physics task; ends on stop() or at the scenario's max time, then ends every stream."""
        await self.lockstep.run(self.scenario.max_sim_time_s)

    def stop(self) -> None:
        self.lockstep.stop()

    def truth(self) -> GroundTruth:
        c = self.core
        c.read_state(full=True)
        w = c.world
        joints = {}
        st = c.servos.true_states()
        for n, side in enumerate(("right", "left")):
            joints[side] = (st[3 * n][0], st[3 * n + 1][0], st[3 * n + 2][0])
        return GroundTruth(
            t_s=c.t_s,
            pos_ned_m=c.true_pos,
            q_wxyz=c.true_q,
            vel_ned_m_s=c.true_vel,
            rates_body_rad_s=c.true_rates,
            contacts=w.contacts(),
            roof=w.roof_plane,
            first_contact_s=dict(c.first_contact_s),
            joints_rad=joints,
        )

    def close(self) -> None:
        self.core.close()

    @property
    def dropped_samples(self) -> int:
        return self.lockstep.dropped


async def run_until(backend: SimBackend, coro: Awaitable[T]) -> T:
    """Run the physics task and `coro` together; stop the physics when `coro` returns (test helper)."""
    async with asyncio.TaskGroup() as tg:
        physics = tg.create_task(backend.run())

        async def _main() -> T:
            try:
                return await coro
            finally:
                backend.stop()

        main = tg.create_task(_main())
    del physics
    return main.result()
