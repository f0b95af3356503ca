"""The lockstep physics task: step the core, publish the step's samples, advance the SimClock, yield.

Shared by uamflight.backends.sim (the ports) and sim.bench, so the benchmark measures the very loop
the app runs. Samples are uamflight.ports dataclasses, stamped with sim time.
"""

from __future__ import annotations

import asyncio

from sim.core import SimCore
from uamflight.clock import SimClock
from uamflight.ports import ArmSide, ArmsSample, GyroSample, JointState, MotorSample
from uamflight.streams import Topic

#: Longest run of physics steps without a yield to the event loop (I/O polling latency, sim time [ms]).
MAX_STEPS_WITHOUT_YIELD = 4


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


class Lockstep:
    """Runs `core` on `clock`: every sample of a step is published before the clock reaches its end."""

    def __init__(self, core: SimCore, clock: SimClock) -> None:
        self.core = core
        self.clock = clock
        self.gyro: Topic[GyroSample] = Topic()
        self.motors: Topic[MotorSample] = Topic()
        self.arms: Topic[ArmsSample] = Topic()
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
        # Yielding to an event loop with nothing ready only polls I/O, and costs ~5 us of a ~33 us step
        # budget. So yield when this step woke someone (samples, due timers) or the loop has ready
        # callbacks, and at least every MAX_STEPS_WITHOUT_YIELD steps for I/O. CPython's loop keeps
        # ready callbacks in `_ready`; on a loop without it, yield every step.
        ready = getattr(asyncio.get_running_loop(), "_ready", None)
        skipped = 0
        try:
            while not self._stop and core.k < k_max:
                core.step()
                woke = bool(core.out_gyro or core.out_motors or core.out_arms)
                if core.out_gyro:
                    if gyro_t.queues:
                        for t, x, y, z in core.out_gyro:
                            gyro_t.publish(GyroSample(t, x, y, z))
                    core.out_gyro.clear()
                if core.out_motors:
                    if motor_t.queues:
                        for t, u in core.out_motors:
                            motor_t.publish(MotorSample(t, u))
                    core.out_motors.clear()
                if core.out_arms:
                    for t, q, qd, cur in core.out_arms:
                        self.latest_arms = s = arms_sample(t, q, qd, cur)
                        if arms_t.queues:
                            arms_t.publish(s)
                    core.out_arms.clear()
                deadline = clock.next_deadline()
                if deadline is not None and deadline <= core.t_s:
                    woke = True
                clock.advance_to(core.t_s)
                if woke or ready is None or ready or skipped >= MAX_STEPS_WITHOUT_YIELD:
                    skipped = 0
                    await sleep(0)
                else:
                    skipped += 1
        finally:
            clock.close()
            gyro_t.close()
            motor_t.close()
            arms_t.close()
