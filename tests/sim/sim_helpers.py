"""Small flight helpers of the SITL tests, on the synchronous core (fast, no event loop)."""

from __future__ import annotations

import math

import numpy as np

from uamflight.config import VehicleConfig
from uamflight_sim.scenario import Scenario
from uamflight_sim.system import SimulatedSystem


def no_roof(**kw: object) -> Scenario:
    return Scenario.model_validate({"roof": {"present": False}, **kw})


def fly_offboard(
    core: SimulatedSystem,
    duration_s: float,
    pos_ned_m: tuple[float, float, float],
    yaw_rad: float = 0.0,
    every_s: float = 0.01,
) -> np.ndarray:
    """Stream an offboard position setpoint for `duration_s`; return rows (t, x, y, z, yaw) of the truth."""
    ap = core.ap
    rows = []
    n = round(duration_s / core.dt_s)
    every = max(1, round(every_s / core.dt_s))
    for i in range(n):
        if i % 20 == 0:  # 50 Hz setpoint stream
            ap.set_setpoint(core.t_s, "position", pos_ned_m, yaw_rad)
            if ap.mode != "offboard":
                ap.start_offboard(core.t_s)
        core.step()
        if i % every == 0:
            core.read_state(full=True)
            w, x, y, z = core.true_q
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            rows.append((core.t_s, *core.true_pos, yaw))
        if len(core.out_gyro) > 5000:
            core.drain()
    core.drain()
    return np.array(rows)


def hover_core(
    vehicle: VehicleConfig, altitude_m: float = 1.5, settle_s: float = 6.0, **kw: object
) -> SimulatedSystem:
    core = SimulatedSystem(vehicle, no_roof(**kw))
    core.ap.arm(0.0)
    core.ap.takeoff(0.0, altitude_m)
    core.run_for(settle_s)
    core.drain()
    return core
