"""The PX4-like autopilot: hover precision, step responses, yaw, take-off and landing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import fly_offboard, hover_core

pytestmark = pytest.mark.sitl


def step_metrics(
    t: np.ndarray, y: np.ndarray, y0: float, y1: float, band: float = 0.05
) -> tuple[float, float]:
    """Overshoot as a fraction of the step and the time after which |y - y1| stays within band * step."""
    step = y1 - y0
    frac = (y - y0) / step
    overshoot = max(0.0, float(frac.max()) - 1.0)
    outside = np.nonzero(np.abs(y - y1) > band * abs(step))[0]
    settle = float(t[outside[-1]] - t[0]) if len(outside) else 0.0
    return overshoot, settle


def test_hover_position_error_below_2_cm_rms(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = hover_core(vehicle, 1.5, settle_s=8.0)
    target = core.ap.hold_pos
    rows = fly_offboard(core, 10.0, target)
    err = rows[:, 1:4] - np.array(target)
    rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    assert rms < 0.02, rms
    core.close()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_1_m_position_step_settles_like_px4(vehicle, axis: int) -> None:  # type: ignore[no-untyped-def]
    core = hover_core(vehicle, 1.5, settle_s=7.0)
    start = np.array(core.ap.hold_pos)
    fly_offboard(core, 1.0, tuple(start))
    goal = start.copy()
    goal[axis] += 1.0 if axis < 2 else -1.0  # z: 1 m up
    rows = fly_offboard(core, 6.0, tuple(goal))
    overshoot, settle = step_metrics(rows[:, 0], rows[:, 1 + axis], start[axis], goal[axis], band=0.10)
    _, settle_5 = step_metrics(rows[:, 0], rows[:, 1 + axis], start[axis], goal[axis], band=0.05)
    print(f"axis {axis}: overshoot {overshoot:.3f}, settle 10% {settle:.2f} s, 5% {settle_5:.2f} s")
    assert overshoot < 0.20, overshoot
    # With MPC_XY_P 1.1 / MPC_Z_P 1.0 the position loop is first order with tau ~ 0.9-1 s behind the
    # velocity loop: within 10 % after < 3 s, within 5 % after ~3.1-3.5 s (as PX4 with these gains).
    assert settle < 3.0, settle
    assert settle_5 < 4.0, settle_5
    core.close()


def test_yaw_90_deg_step_settles(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = hover_core(vehicle, 1.5, settle_s=7.0)
    target = core.ap.hold_pos
    rows = fly_offboard(core, 8.0, target, yaw_rad=math.pi / 2)
    overshoot, settle = step_metrics(rows[:, 0], rows[:, 4], 0.0, math.pi / 2)
    print(f"yaw: overshoot {overshoot:.3f}, settle 5% {settle:.2f} s")
    assert overshoot < 0.20, overshoot
    assert settle < 5.0, settle
    # Yaw must not cost the position hold.
    assert float(np.max(np.abs(rows[:, 1:4] - np.array(target)))) < 0.1
    core.close()


def test_takeoff_then_land_disarms(vehicle) -> None:  # type: ignore[no-untyped-def]
    core = hover_core(vehicle, 1.0, settle_s=5.0)
    ap = core.ap
    assert ap.mode == "hold" and not ap.landed
    core.read_state(full=True)
    assert core.true_pos[2] == pytest.approx(ap.home[2] - 1.0, abs=0.05)
    ap.land(core.t_s)
    for _ in range(15):
        core.run_for(1.0)
        if not ap.armed:
            break
    assert not ap.armed and ap.landed and ap.mode == "disarmed"
    core.read_state(full=True)
    assert core.true_pos[2] == pytest.approx(ap.home[2], abs=0.03)
    core.close()
