"""The blocked contact channel (uamflight.model.blocked.BlockedChannel) on synthetic strokes: the arm
extends while the end-effector stands still in the world (a touch) vs a gust, an earlier drift, a slow arm."""

from __future__ import annotations

from dataclasses import dataclass, field

from uamflight.config import load_mission
from uamflight.model.blocked import BlockedChannel

TICK_S = 0.02  # the mission's tick: the channel is updated once per tick
DIR_B = (0.0, 0.6, 0.8)  # body frame, unit
START_B = (0.0, 0.40, 0.25)


@dataclass
class _World:
    """Level vehicle at `body` (NED); the arm's end-effector at START_B + extension * DIR_B (body)."""

    t: float = 0.0
    body: list[float] = field(default_factory=lambda: [0.0, 0.0, -1.5])
    extension_m: float = 0.0

    def ee_body(self) -> tuple[float, float, float]:
        return (
            START_B[0] + self.extension_m * DIR_B[0],
            START_B[1] + self.extension_m * DIR_B[1],
            START_B[2] + self.extension_m * DIR_B[2],
        )

    def ee_world(self) -> tuple[float, float, float]:
        b, e = self.body, self.ee_body()  # level: body axes = world axes
        return (b[0] + e[0], b[1] + e[1], b[2] + e[2])


def _stroke(w: _World, seconds: float, arm_m_s: float, body_m_s: tuple[float, float, float]) -> float | None:
    """Run the check every tick; the time of the first blocked tick, or None."""
    channel = BlockedChannel(load_mission().probing, w.ee_body(), DIR_B)
    for _ in range(round(seconds / TICK_S)):
        w.t += TICK_S
        w.extension_m += arm_m_s * TICK_S
        for i in range(3):
            w.body[i] += body_m_s[i] * TICK_S
        if channel.update(w.t, w.ee_world(), w.ee_body()):
            return w.t
    return None


def _free_stroke_then(w: _World, seconds: float) -> None:
    assert _stroke(w, seconds, 0.05, (0.0, 0.0, 0.0)) is None  # free air: the end-effector advances


def test_a_touch_the_arm_pushes_the_vehicle_away_from_is_blocked() -> None:
    w = _World()
    _free_stroke_then(w, 1.0)
    t0 = w.t
    # Touch: the end-effector stays, the arm keeps extending at 5 cm/s, the vehicle recedes as fast.
    t = _stroke(w, 3.0, 0.05, (0.0, -0.05 * DIR_B[1], -0.05 * DIR_B[2]))
    assert t is not None and 0.7 <= t - t0 <= 1.0  # 4 cm of extension at 5 cm/s


def test_a_gust_pushing_the_vehicle_sideways_is_not_blocked() -> None:
    w = _World()
    _free_stroke_then(w, 1.0)
    # 8 cm/s back along the stroke and 5 cm/s sideways: the lag opens, but the end-effector moves.
    assert _stroke(w, 2.0, 0.05, (0.05, -0.08 * DIR_B[1], -0.08 * DIR_B[2])) is None


def test_a_lag_left_by_an_earlier_drift_is_not_blocked() -> None:
    w = _World()
    _free_stroke_then(w, 0.5)
    assert _stroke(w, 1.0, 0.05, (0.0, -0.1 * DIR_B[1], -0.1 * DIR_B[2])) is None  # pushed back 10 cm
    # The vehicle holds again; the end-effector advances (slowly, the arm near its speed limit).
    assert _stroke(w, 3.0, 0.02, (0.0, 0.0, 0.0)) is None


def test_an_arm_that_does_not_extend_is_not_blocked() -> None:
    w = _World()
    _free_stroke_then(w, 1.0)
    assert _stroke(w, 3.0, 0.0, (0.0, 0.0, 0.0)) is None  # end-effector still, but the arm is too
