"""`uamflight bench sim`: real-time factor of the SITL world, measured as the app runs it.

Both cases run the lockstep loop the SimBackend runs (uamflight_sim.inprocess.lockstep) on an asyncio loop at
1 kHz
physics, with the consumers the app has (gyro, motors and arms streams drained) and an offboard stream:
- hover: 1.5 m hover, both arms moving sinusoidally (joint commands at 50 Hz);
- roof: disarmed, resting on the 30.5 deg roof in the landing pose (four contacts).
RTF = simulated seconds / wall seconds, the median of REPEATS runs (`*_min`, `*_max`: the spread).
`cpu_rtf_*` uses process CPU time instead, which is what to compare when other jobs share the machine.
`--scenario NAME` runs both cases with that scenario's `hardware:` section and roof profile (e.g.
`hardware`: the cost of the error models); the roof and start stay the cases' own.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

from uamflight.clock import SimClock
from uamflight.config import load_vehicle
from uamflight.config.vehicle import ArmSide
from uamflight_sim.inprocess.lockstep import Lockstep
from uamflight_sim.physics.servos import ARM_OFFSET
from uamflight_sim.plant.poses import landing_joints, rest_on_roof
from uamflight_sim.scenario import Scenario, load_scenario
from uamflight_sim.system import SimulatedSystem

TARGET_HOVER = 30.0
TARGET_ROOF = 8.0
ARM_SIGN: tuple[tuple[ArmSide, float], ...] = (("right", 1.0), ("left", -1.0))  # mirrored arms


async def _drain(it: AsyncIterator[Any]) -> None:
    async for _ in it:
        pass


def _measure(
    core: SimulatedSystem, seconds: float, work: Callable[[SimClock], Awaitable[None]]
) -> tuple[float, float]:
    """Run the lockstep loop with the app's three consumers and `work`; wall and CPU seconds of `work`."""
    clock = SimClock()
    loop = Lockstep(core, clock)

    async def main() -> tuple[float, float]:
        async with asyncio.TaskGroup() as tg:
            physics = tg.create_task(loop.run(seconds + 30.0))
            for topic in (loop.gyro, loop.motors, loop.arms):
                tg.create_task(_drain(topic.subscribe()))
            await clock.sleep(0.5)  # warm-up
            w0, c0 = time.perf_counter(), time.process_time()
            await work(clock)
            w, c = time.perf_counter() - w0, time.process_time() - c0
            loop.stop()
        del physics
        return w, c

    return asyncio.run(main())


def _with_profile(sc: Scenario, profile: Scenario | None) -> Scenario:
    """`sc` with the profile's hardware section and roof surface (None: `sc` as it is)."""
    if profile is None:
        return sc
    roof = sc.roof.model_copy(update={"profile": profile.roof.profile})
    return sc.model_copy(update={"hardware": profile.hardware, "roof": roof})


def _hover(seconds: float, profile: Scenario | None = None) -> dict[str, float]:
    vehicle = load_vehicle()
    core = SimulatedSystem(
        vehicle, _with_profile(Scenario.model_validate({"roof": {"present": False}}), profile)
    )
    ap = core.ap

    async def work(clk: SimClock) -> None:
        ap.arm(clk.now())
        ap.takeoff(clk.now(), 1.5)
        t_end = clk.now() + seconds
        k = 0
        while clk.now() < t_end:
            t = clk.now()
            if k % 2 == 0:  # 25 Hz offboard stream
                ap.set_setpoint(t, "position", (0.0, 0.0, -1.6), 0.0)
                if ap.mode == "hold":
                    ap.start_offboard(t)
            for side, s in ARM_SIGN:  # both arms, sinusoids within the joint limits
                first = ARM_OFFSET[side]
                q = (
                    s * (math.pi / 3 + 0.3 * math.sin(t)),
                    0.2 * math.sin(1.3 * t),
                    s * (1.5 - 0.3 * math.sin(0.7 * t)),
                )
                core.servos.command(first, q, 0.5)
            k += 1
            await clk.sleep(0.02)

    try:
        wall, cpu = _measure(core, seconds, work)
    finally:
        core.close()
    return {"rtf_hover": seconds / wall, "cpu_rtf_hover": seconds / cpu}


def _roof(seconds: float, profile: Scenario | None = None) -> dict[str, float]:
    vehicle = load_vehicle()
    sc = _with_profile(load_scenario("paper-30.5"), profile)
    core = SimulatedSystem(vehicle, sc)
    joints = landing_joints(vehicle, sc.roof.incline_deg)
    core.place_at_rest(*rest_on_roof(vehicle, sc.roof, joints), joints)

    async def work(clk: SimClock) -> None:
        await clk.sleep(seconds)

    try:
        wall, cpu = _measure(core, seconds, work)
        contacts = len([c for c in core.world.contacts() if c.other == "roof"])
    finally:
        core.close()
    return {"rtf_roof": seconds / wall, "cpu_rtf_roof": seconds / cpu, "roof_contacts": float(contacts)}


#: Each case runs this many times; the median is reported (other jobs and the VM host only slow a run
#: down, and one slow run should not decide the result), the spread next to it.
REPEATS = 3


def _median_of(runs: list[dict[str, float]], key: str) -> dict[str, float]:
    vals = sorted(r[key] for r in runs)
    return {key: vals[len(vals) // 2], f"{key}_min": vals[0], f"{key}_max": vals[-1]}


def run_bench(args: argparse.Namespace) -> int:
    quick = getattr(args, "quick", False)
    seconds = 5.0 if quick else 20.0
    repeats = 1 if quick else REPEATS
    name = getattr(args, "scenario", None)
    profile = None if name is None else load_scenario(name)
    out: dict[str, float | bool | str] = {"physics_hz": 1000.0, "sim_seconds": seconds, "repeats": repeats}
    out["profile"] = "ideal" if profile is None else profile.name
    for case in (_hover, _roof):
        runs = [case(seconds, profile) for _ in range(repeats)]
        for key in runs[0]:
            if key.startswith(("rtf_", "cpu_rtf_")):
                out.update(_median_of(runs, key))
            else:
                out[key] = runs[-1][key]
    hover, roof = float(out["rtf_hover"]), float(out["rtf_roof"])
    out["meets_targets"] = bool(hover >= TARGET_HOVER and roof >= TARGET_ROOF)
    if getattr(args, "json", False):
        print(json.dumps(out))
    else:
        for label, name, target in (
            ("hover, arms moving ", "hover", TARGET_HOVER),
            ("resting on 30.5 deg", "roof", TARGET_ROOF),
        ):
            print(
                f"{label}: RTF {out[f'rtf_{name}']:6.1f} x (median of {repeats}, "
                f"{out[f'rtf_{name}_min']:.1f}-{out[f'rtf_{name}_max']:.1f}; "
                f"CPU {out[f'cpu_rtf_{name}']:5.1f} x), "
                f"target >= {target:g}"
            )
    return 0 if out["meets_targets"] else 1
