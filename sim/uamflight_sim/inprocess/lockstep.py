"""The lockstep physics task: step the core, publish the step's samples, advance the SimClock, yield.

Shared by uamflight_sim.inprocess.backend (the ports) and uamflight_sim.inprocess.bench, so the benchmark
measures the very loop
the app runs. Samples are uamflight.ports dataclasses, stamped with sim time.
"""

from __future__ import annotations

import asyncio
import math
import time

from uamflight.clock import SimClock
from uamflight.ports import ArmSide, ArmsSample, GyroSample, JointState, MotorSample
from uamflight.streams import FanOut
from uamflight_sim.system import SimulatedSystem

#: Longest run of physics steps without a yield to the event loop (I/O polling latency, sim time [ms]).
MAX_STEPS_WITHOUT_YIELD = 4
#: With a speed set: sleep once the sim is this far ahead of its wall-clock schedule [s].
PACE_SLACK_S = 0.002
#: With a speed set: a sim this far behind its schedule re-anchors it instead of bursting to catch up [s].
PACE_MAX_LAG_S = 0.05


def arms_sample(t: float, q: list[float], qd: list[float], cur: list[float]) -> ArmsSample:
    def js(side: ArmSide, i: int) -> JointState:
        return JointState(
            side,
            t,
            (q[i], q[i + 1], q[i + 2]),
            (qd[i], qd[i + 1], qd[i + 2]),
            (cur[i], cur[i + 1], cur[i + 2]),
        )

    return ArmsSample(t, js("right", 0), js("left", 3))


def first_step_at(t_s: float, dt_s: float) -> int:
    """The first step k whose end time k * dt_s (as SimulatedSystem computes it) is at or after t_s."""
    k = max(0, math.ceil(t_s / dt_s))
    while k * dt_s < t_s:
        k += 1
    while k > 0 and (k - 1) * dt_s >= t_s:
        k -= 1
    return k


def check_speed(speed: float | None) -> None:
    if speed is not None and not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed must be a positive factor, got {speed!r}")


class Lockstep:
    """Runs `core` on `clock`: every sample of a step is published before the clock reaches its end."""

    def __init__(self, core: SimulatedSystem, clock: SimClock, speed: float | None = None) -> None:
        """`speed`: at most this many sim seconds per wall second (None: as fast as the machine goes)."""
        check_speed(speed)
        self.core = core
        self.clock = clock
        self.speed = speed
        self.gyro: FanOut[GyroSample] = FanOut()
        self.motors: FanOut[MotorSample] = FanOut()
        self.arms: FanOut[ArmsSample] = FanOut()
        self.latest_arms: ArmsSample = arms_sample(0.0, core.servos.target, [0.0] * 6, [0.0] * 6)
        self._stop = False

    def stop(self) -> None:
        self._stop = True

    @property
    def dropped(self) -> int:
        return self.gyro.dropped + self.motors.dropped + self.arms.dropped

    async def run(self, max_sim_time_s: float) -> None:
        """The physics task; ends on stop() or at the scenario's max time, then ends every stream."""
        core, clock = self.core, self.clock
        gyro_t, motor_t, arms_t = self.gyro, self.motors, self.arms
        k_max = round(max_sim_time_s / core.dt_s)
        sleep = asyncio.sleep
        # Yielding to an event loop with nothing ready only polls I/O and costs several us of a ~33 us
        # step budget. So the core steps in batches that end at the first step producing a sample, at
        # the step a SimClock timer falls due, or after MAX_STEPS_WITHOUT_YIELD + 1 steps (I/O polling,
        # thread-safe callbacks); the loop yields after each batch. On an event loop that is not
        # CPython's (no `_ready`), yield every step.
        every_step = getattr(asyncio.get_running_loop(), "_ready", None) is None
        batch = 1 if every_step else MAX_STEPS_WITHOUT_YIELD + 1
        dt = core.dt_s
        out_gyro, out_motors, out_arms = core.out_gyro, core.out_motors, core.out_arms
        speed = self.speed
        wall = time.perf_counter
        t0_sim, t0_wall = core.t_s, wall()
        try:
            while not self._stop and core.k < k_max:
                k_limit = min(k_max, core.k + batch)
                deadline = clock.next_deadline()
                if deadline is not None:
                    k_limit = min(k_limit, max(core.k + 1, first_step_at(deadline, dt)))
                core.step_until_sample(k_limit)
                if out_gyro:
                    if gyro_t.subscribers:
                        for t, x, y, z in out_gyro:
                            gyro_t.publish(GyroSample(t, x, y, z))
                    out_gyro.clear()
                if out_motors:
                    if motor_t.subscribers:
                        for t, u in out_motors:
                            motor_t.publish(MotorSample(t, u))
                    out_motors.clear()
                if out_arms:
                    for t, q, qd, cur in out_arms:
                        self.latest_arms = s = arms_sample(t, q, qd, cur)
                        if arms_t.subscribers:
                            arms_t.publish(s)
                    out_arms.clear()
                clock.advance_to(core.t_s)
                if speed is not None:
                    # Paced (watching it live): the streams then reach a ground station at the drone's
                    # rates instead of in bursts many times faster.
                    ahead_s = (core.t_s - t0_sim) / speed - (wall() - t0_wall)
                    if ahead_s > PACE_SLACK_S:
                        await sleep(ahead_s)
                        continue
                    if ahead_s < -PACE_MAX_LAG_S:
                        t0_sim, t0_wall = core.t_s, wall()
                await sleep(0)
        finally:
            clock.close()
            gyro_t.close()
            motor_t.close()
            arms_t.close()
