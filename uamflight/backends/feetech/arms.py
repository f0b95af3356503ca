"""`FeetechArms`: the `Arms` port over six STS servos on one bus.

Joint <-> servo mapping (one choice, used both ways and tested for round trips):

    servo_angle_rad = (steps - 2048) * 2 pi / 4096          (2048 = the servo's mid position)
    joint_rad       = offset_rad + direction * servo_angle_rad / gear_ratio
    steps           = 2048 + round(direction * (joint_rad - offset_rad) * gear_ratio * 4096 / (2 pi))

so a servo at mid position puts its joint at `offset_rad`. With the 4:1 pivot the goal spans more than
one servo turn; positions are sign-magnitude (bit 15, +-32767 steps = +-8 turns), which the servos
accept in multi-turn mode (angle limits 0/0). Speeds map with the same ratio: steps/s = |q_dot| *
ratio * 4096 / 2 pi, at least 1 because Goal_Speed 0 means "as fast as you can".

Each cycle: one SYNC_READ of addresses 56-70 for all six servos, then (torque on) one SYNC_WRITE of
Goal_Position/Goal_Time/Goal_Speed. `command()` only validates and stores goals; the cycle writes them,
so a refused command can never reach the wire.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Self

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.feetech.codec import Packet
from uamflight.config.app import FeetechArmsConfig
from uamflight.config.vehicle import ARM_SIDES, ServoConfig, VehicleConfig
from uamflight.errors import (
    ArmsError,
    JointLimitError,
    ServoBusError,
    ServoChecksumError,
    ServoLost,
    ServoProtocolError,
    ServoTimeout,
)
from uamflight.model.arm import pivots_separated, within_limits
from uamflight.ports import FAULT_LOST, ArmSide, ArmsSample, Clock, JointState, Vec3

if TYPE_CHECKING:
    from uamflight.ports import Arms

log = logging.getLogger(__name__)

RAD_PER_STEP = 2.0 * math.pi / regs.STEPS_PER_REV
MAX_GOAL_STEPS = (1 << 15) - 1
_SAMPLE_QUEUE = 256
#: A failed servo port (an unplugged adapter) is reopened at most this often [s]
PORT_RETRY_S = 0.5


def steps_to_joint_rad(steps: int, servo: ServoConfig) -> float:
    return servo.offset_rad + servo.direction * (steps - regs.CENTER_STEPS) * RAD_PER_STEP / servo.gear_ratio


def joint_rad_to_steps(q_rad: float, servo: ServoConfig) -> int:
    return regs.CENTER_STEPS + round(
        servo.direction * (q_rad - servo.offset_rad) * servo.gear_ratio / RAD_PER_STEP
    )


def steps_s_to_joint_rad_s(steps_s: int, servo: ServoConfig) -> float:
    return servo.direction * steps_s * RAD_PER_STEP / servo.gear_ratio


def joint_speed_to_steps_s(speed_rad_s: float, servo: ServoConfig) -> int:
    return max(1, min(MAX_GOAL_STEPS, round(abs(speed_rad_s) * servo.gear_ratio / RAD_PER_STEP)))


@dataclass(frozen=True, slots=True)
class _Joint:
    side: ArmSide
    index: int
    servo: ServoConfig


class FeetechArms:
    """Both arms on one Feetech bus. `async with FeetechArms(...)`, then run `run()` as the cycle task."""

    def __init__(
        self, vehicle: VehicleConfig, backend: FeetechArmsConfig, clock: Clock, bus: FeetechBus | None = None
    ) -> None:
        self._vehicle = vehicle
        self._backend = backend
        self._clock = clock
        self.bus = bus if bus is not None else FeetechBus(backend.port, backend.baud, backend.retries)
        self._joints = tuple(
            _Joint(side, i, servo) for side in ARM_SIDES for i, servo in enumerate(vehicle.arms[side].servos)
        )
        self.servo_ids = tuple(j.servo.id for j in self._joints)
        self.models: dict[int, int] = {}
        self.lost_servo_ids: set[int] = set()
        self.port_down_since_s: float | None = None  # the port failed then, and has not come back
        self.port_failures = 0
        self._port_retry_s = -math.inf
        self.cycles = 0
        self.overruns = 0
        self.dropped_samples = 0
        self._torque_on = False
        self._goal_q: dict[ArmSide, Vec3] = {}
        self._goal_slots: dict[int, bytes] = {}
        self._latest: dict[ArmSide, JointState] = {}
        self._queue: asyncio.Queue[ArmsSample | BaseException] = asyncio.Queue(_SAMPLE_QUEUE)

    # --- lifecycle ------------------------------------------------------------------------------------

    async def open(self) -> None:
        """Open the bus, find all six servos, read their models, take the present pose as the goal."""
        if not self.bus.is_open:
            await self.bus.open()
        replies = await self.bus.sync_read(regs.FIRMWARE_MAJOR.address, 5, self.servo_ids)
        for joint in self._joints:
            number = codec.decode_register(regs.MODEL_NUMBER, replies[joint.servo.id].params, 3)
            self.models[joint.servo.id] = number
            if regs.model_name(number) != joint.servo.model:
                log.warning(
                    "servo %d: model %s (%d), config says %s",
                    joint.servo.id,
                    regs.model_name(number),
                    number,
                    joint.servo.model,
                )
        await self.cycle()
        for side in ARM_SIDES:
            self._goal_q[side] = self._latest[side].q_rad
        speed = min(a.max_joint_speed_rad_s for a in self._vehicle.arms.values())
        for side in ARM_SIDES:
            self._store_goals(side, self._goal_q[side], speed)

    async def close(self) -> None:
        """Torque off (best effort: the bus may be what failed), then close the port."""
        try:
            if self._torque_on and self.bus.is_open:
                await self._write_torque(0)
        except ArmsError as exc:
            log.warning("torque off at close failed: %s", exc)
        finally:
            await self.bus.close()

    async def __aenter__(self) -> Self:
        await self.open()
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    # --- the Arms port --------------------------------------------------------------------------------

    async def enable(self) -> None:
        """Hold the present pose, torque on, Lock = 1 (no EEPROM write can persist in flight)."""
        if self.lost_servo_ids:
            raise ServoLost(tuple(sorted(self.lost_servo_ids)), self._backend.on_servo_lost)
        speed = min(a.max_joint_speed_rad_s for a in self._vehicle.arms.values())
        for side in ARM_SIDES:
            self._goal_q[side] = self._latest[side].q_rad
            self._store_goals(side, self._goal_q[side], speed)
        await self.bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, self._goal_slots)
        await self.bus.sync_write(regs.LOCK.address, 1, dict.fromkeys(self.servo_ids, b"\x01"))
        await self._write_torque(1)
        self._torque_on = True

    async def disable(self) -> None:
        self._torque_on = False
        await self._write_torque(0)

    def command(self, side: ArmSide, q_rad: Vec3, speed_rad_s: float) -> None:
        """Validate against limits and the pivot rule, then store the goals for the next cycle."""
        if not self._latest:
            raise ArmsError("arms not open: no servo state yet")
        if self.lost_servo_ids:
            raise ServoLost(tuple(sorted(self.lost_servo_ids)), self._backend.on_servo_lost)
        q = (float(q_rad[0]), float(q_rad[1]), float(q_rad[2]))
        arm = self._vehicle.arms[side]
        if not all(math.isfinite(v) for v in q) or not within_limits(q, arm):
            raise JointLimitError(f"{side} arm: q = {q} rad is outside the joint limits")
        if not math.isfinite(speed_rad_s) or speed_rad_s <= 0.0:
            raise JointLimitError(f"{side} arm: speed {speed_rad_s} rad/s must be positive")
        other: ArmSide = "left" if side == "right" else "right"
        min_sep = self._vehicle.pivot_separation_min_rad
        # against where the other pivot is going and where it is now: it may be on its way
        for q1_other in (self._goal_q[other][0], self._latest[other].q_rad[0]):
            if not pivots_separated(q[0], q1_other, min_sep):
                raise JointLimitError(
                    f"{side} arm: q1 = {q[0]:.3f} rad within {min_sep} rad of the {other} pivot "
                    f"({q1_other:.3f}): the pivots share one ring gear"
                )
        for i, servo in enumerate(arm.servos):
            if abs(joint_rad_to_steps(q[i], servo)) > MAX_GOAL_STEPS:
                raise JointLimitError(f"{side} arm: q{i + 1} = {q[i]} rad beyond the servo's position range")
        self._goal_q[side] = q
        self._store_goals(side, q, min(speed_rad_s, arm.max_joint_speed_rad_s))

    def state(self, side: ArmSide) -> JointState:
        try:
            return self._latest[side]
        except KeyError:
            raise ArmsError("arms not open: no servo state yet") from None

    async def samples(self) -> AsyncIterator[ArmsSample]:
        """Every cycle's sample in order (one consumer). A bus failure is raised here too."""
        while True:
            item = await self._queue.get()
            if isinstance(item, BaseException):
                raise item
            yield item

    @property
    def torque_enabled(self) -> bool:
        return self._torque_on

    def goal_q(self, side: ArmSide) -> Vec3:
        return self._goal_q[side]

    # --- the cycle ------------------------------------------------------------------------------------

    async def run(self) -> None:
        """The cycle task at `cycle_hz` on the injected clock; returns only by cancellation (a failed port
        is lost servos and retried in `cycle`; anything else that escapes it ends the stream)."""
        period_s = 1.0 / self._backend.cycle_hz
        t_next = self._clock.now()
        while True:
            try:
                await self.cycle()
            except ServoBusError as exc:
                self._push(exc)
                raise
            t_next += period_s
            now = self._clock.now()
            if t_next < now:  # late: skip the missed slots rather than burst to catch up
                self.overruns += 1
                t_next = now
            await self._clock.sleep_until(t_next)

    async def cycle(self) -> ArmsSample:
        """One full-state read (and goal write when torque is on); returns and queues the sample.

        A failed port (an unplugged adapter) loses every servo, as silence does (`on_servo_lost`), and
        the cycle goes on: it tries to reopen the port every `PORT_RETRY_S`; when the adapter is back the
        servos report again, still flagged lost until `clear_lost` (an operator's decision)."""
        t_s = self._clock.now()
        missing: tuple[int, ...] = ()
        if self.bus.failure is not None:  # seen between cycles (the bus's reader): down from now
            self._port_failed(t_s, self.bus.failure)
        if self.port_down_since_s is not None:
            await self._retry_port(t_s)
        try:
            replies = await self.bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, self.servo_ids)
        except ServoTimeout as exc:
            replies = {i: Packet(i, code, data) for i, (code, data) in exc.received.items()}
            missing = exc.servo_ids
        except (ServoChecksumError, ServoProtocolError) as exc:
            replies = {}
            missing = (exc.servo_id,) if exc.servo_id in self.servo_ids else self.servo_ids
        except ServoBusError as exc:
            if not self.bus.failed and self.port_down_since_s is None:
                raise  # not a failure: the port was closed on purpose (the stream ends, as it should)
            self._port_failed(t_s, exc)
            replies, missing = {}, self.servo_ids
        new_lost = [i for i in missing if i not in self.lost_servo_ids]
        sample = self._decode(t_s, replies)
        if new_lost:
            await self._servo_lost(tuple(new_lost))
        slots = {i: s for i, s in self._goal_slots.items() if i not in self.lost_servo_ids}
        if self._torque_on and slots:
            try:
                await self.bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, slots)
            except ServoBusError as exc:  # the next cycle loses every servo and retries the port
                self._port_failed(t_s, exc)
        self.cycles += 1
        self._push(sample)
        return sample

    def _port_failed(self, t_s: float, exc: ServoBusError) -> None:
        if self.port_down_since_s is None:
            self.port_down_since_s = t_s
            self.port_failures += 1
            log.error("servo port failed (%s); every servo lost, the port is retried", exc)

    async def _retry_port(self, t_s: float) -> None:
        if t_s - self._port_retry_s < PORT_RETRY_S:
            return
        self._port_retry_s = t_s
        try:
            await self.bus.reopen()
        except ServoBusError:
            return  # not back yet
        down = t_s - (self.port_down_since_s if self.port_down_since_s is not None else t_s)
        log.warning("servo port %s is back after %.1f s; the lost servos stay flagged", self.bus.port, down)
        self.port_down_since_s = None

    def _decode(self, t_s: float, replies: dict[int, Packet]) -> ArmsSample:
        per_side: dict[ArmSide, list[tuple[float, float, float, float, int]]] = {"right": [], "left": []}
        for joint in self._joints:
            sid = joint.servo.id
            packet = replies.get(sid)
            if packet is None:
                prev = self._latest.get(joint.side)
                if sid not in self.lost_servo_ids:
                    self.lost_servo_ids.add(sid)
                if prev is None:
                    per_side[joint.side].append((math.nan, 0.0, 0.0, math.nan, FAULT_LOST))
                else:
                    k = joint.index
                    per_side[joint.side].append(
                        (prev.q_rad[k], 0.0, prev.current_a[k], prev.temperature_c[k], FAULT_LOST)
                    )
                continue
            fb = codec.decode_feedback(packet.params)
            per_side[joint.side].append(
                (
                    steps_to_joint_rad(fb.position_steps, joint.servo),
                    steps_s_to_joint_rad_s(fb.speed_steps_s, joint.servo),
                    # The servo's sign turned into the joint's (JointState.current_a: as the joint torque).
                    joint.servo.direction * fb.current_counts * regs.CURRENT_A_PER_COUNT,
                    float(fb.temperature_c),
                    fb.status | packet.code | (FAULT_LOST if sid in self.lost_servo_ids else 0),
                )
            )
        states = {}
        for side, v in per_side.items():
            states[side] = JointState(
                side=side,
                t_s=t_s,
                q_rad=(v[0][0], v[1][0], v[2][0]),
                qdot_rad_s=(v[0][1], v[1][1], v[2][1]),
                current_a=(v[0][2], v[1][2], v[2][2]),
                temperature_c=(v[0][3], v[1][3], v[2][3]),
                fault_flags=(v[0][4], v[1][4], v[2][4]),
            )
        self._latest = states
        return ArmsSample(t_s, states["right"], states["left"])

    async def _servo_lost(self, servo_ids: tuple[int, ...]) -> None:
        action = self._backend.on_servo_lost
        log.error("servo(s) %s stopped answering; safe state: %s", servo_ids, action)
        self.lost_servo_ids.update(servo_ids)
        if action == "torque_off":
            self._torque_on = False
            try:
                await self._write_torque(0)
            except ArmsError:
                log.exception("torque off after servo loss failed")
        # "hold": the cycle keeps writing the last goals to the servos that still answer

    def clear_lost(self) -> None:
        """Operator decision after a servo came back (the loss is latched until then)."""
        self.lost_servo_ids.clear()

    def _store_goals(self, side: ArmSide, q: Vec3, speed_rad_s: float) -> None:
        for i, servo in enumerate(self._vehicle.arms[side].servos):
            steps = joint_rad_to_steps(q[i], servo)
            self._goal_slots[servo.id] = codec.encode_goal(steps, joint_speed_to_steps_s(speed_rad_s, servo))

    async def _write_torque(self, value: int) -> None:
        """Torque on/off for all six in one frame, then read back: a sync write gets no reply."""
        await self.bus.sync_write(
            regs.TORQUE_ENABLE.address, 1, dict.fromkeys(self.servo_ids, bytes((value,)))
        )
        replies = await self.bus.sync_read(regs.TORQUE_ENABLE.address, 1, self.servo_ids)
        wrong = sorted(i for i, p in replies.items() if p.params[0] != value)
        if wrong:
            raise ArmsError(f"servo {wrong}: torque enable reads back other than {value}")

    def _push(self, item: ArmsSample | BaseException) -> None:
        if self._queue.full():
            self._queue.get_nowait()  # a slow consumer must not stall the bus: drop the oldest
            self.dropped_samples += 1
        self._queue.put_nowait(item)


if TYPE_CHECKING:

    def _implements_the_port(arms: FeetechArms) -> Arms:
        return arms  # mypy checks FeetechArms against the Arms protocol here
