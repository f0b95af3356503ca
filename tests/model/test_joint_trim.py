"""model.joint_trim: a joint settled outside its tolerance gets its command shifted by the error left."""

from __future__ import annotations

import pytest

from uamflight.config import VehicleConfig
from uamflight.model.arm import clamp_to_limits
from uamflight.model.joint_trim import MAX_TRIM_RAD, SETTLE_S, JointTrim

GOAL = (1.0, -0.5, 1.6)


def _servo(cmd: tuple[float, float, float], sag: tuple[float, float, float]) -> tuple[float, float, float]:
    """A loaded servo: it holds its command minus a constant sag."""
    return (cmd[0] - sag[0], cmd[1] - sag[1], cmd[2] - sag[2])


def test_a_settled_sag_is_trimmed_away_and_a_joint_inside_the_tolerance_is_left() -> None:
    trim, sag = JointTrim(GOAL, tol_rad=0.01), (0.0, 0.02, 0.005)
    cmd, t = trim.command(), 0.0
    sent = []
    while t < 3.0:
        new = trim.update(t, _servo(cmd, sag))
        if new is not None:
            cmd = new
            sent.append((t, new))
        t += 0.02
    assert len(sent) == 1 and sent[0][0] == pytest.approx(SETTLE_S, abs=0.03)
    q = _servo(cmd, sag)
    assert q[1] == pytest.approx(GOAL[1]) and q[2] == GOAL[2] - 0.005  # joint 3 was within 0.01
    assert cmd[0] == GOAL[0]


def test_nothing_is_trimmed_while_the_joint_moves() -> None:
    trim = JointTrim(GOAL, tol_rad=0.01)
    for k in range(200):  # 4 s, still approaching at 0.05 rad/s
        assert trim.update(k * 0.02, (GOAL[0] - 0.5 + 0.001 * k, GOAL[1], GOAL[2])) is None


def test_the_trim_is_capped_for_a_joint_held_far_off() -> None:
    trim = JointTrim(GOAL, tol_rad=0.01)
    stuck = (GOAL[0], GOAL[1] + 0.2, GOAL[2])  # an obstacle holds q2 0.2 rad off, whatever is sent
    for k in range(500):
        trim.update(k * 0.02, stuck)
    assert trim.trim_rad[1] == -MAX_TRIM_RAD and trim.trim_rad[0] == trim.trim_rad[2] == 0.0


def test_clamp_to_limits_clips_each_joint_into_its_range(vehicle: VehicleConfig) -> None:
    arm = vehicle.arms["right"]
    lo, hi = arm.limits[1].min_rad, arm.limits[1].max_rad
    assert clamp_to_limits((0.1, hi + 0.05, -9.0), arm) == (0.1, hi, arm.limits[2].min_rad)
    assert clamp_to_limits((0.1, lo + 0.01, 0.2), arm) == (0.1, lo + 0.01, 0.2)
