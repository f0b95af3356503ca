"""The blocked-contact channel: the arm extends along its stroke while its end-effector stands still.

The arm pushes the vehicle away instead of advancing (the body moves, the end-effector does not): that
is what a touch looks like when its force line passes near the CoM and the roll torque stays small.
So: since the end-effector last stood still in the world (within `blocked_still_m`), for at least
`blocked_hold_s`, the arm has extended along the stroke by `blocked_lag_m` (measured joints). Measured
from when it stopped, not from the stroke start: a gust or a drift that displaced the vehicle earlier in
the stroke leaves a lag behind but no end-effector standing still while the arm extends (campaign runs
with gusts had such false contacts); an arm lagging its own command (a servo at its speed limit) does
not extend.

The press guard belongs here too: a torque residual above `probing.max_press_torque_nm` during a stroke
means the arm is pressing on something however its end-effector moves (one sliding down a sheet's flank
is not still, and a touch whose joints jerked at the detection sample does not localize): the stroke
stops there and the end-effector is the contact, rather than pressing on blind to the workspace end (a
SITL run rolled over doing so, 3.6 N m).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uamflight.config.probing import ProbingConfig

Vec3f = tuple[float, float, float]


class BlockedChannel:
    """One arm's stroke: `update` once per mission tick, True while the end-effector is blocked."""

    __slots__ = ("_dir_b", "_hold_s", "_lag_m", "_origin_b", "_press_nm2", "_still_m", "extension_at_still_m",
                 "pressed", "still_at_world_m", "still_since_s")  # fmt: skip

    def __init__(self, cfg: ProbingConfig, origin_body_m: Vec3f, dir_body: Vec3f) -> None:
        """`origin_body_m`: the end-effector (measured joints) at the stroke start; `dir_body`: unit."""
        self._lag_m = cfg.blocked_lag_m
        self._hold_s = cfg.blocked_hold_s
        self._still_m = cfg.blocked_still_m
        self._origin_b = origin_body_m
        self._dir_b = dir_body
        self.still_since_s: float | None = None  # when the end-effector last came to stand still
        self.still_at_world_m: Vec3f = (0.0, 0.0, 0.0)  # where it did, world NED
        self.extension_at_still_m = 0.0  # the arm's extension along the stroke then
        self._press_nm2 = cfg.max_press_torque_nm**2
        self.pressed = False  # the last True of `update` came from the press guard

    @property
    def enabled(self) -> bool:
        return self._lag_m > 0.0 or self._press_nm2 > 0.0

    def update(
        self, t_s: float, p_ee_world_m: Vec3f, p_ee_body_m: Vec3f, tau_nm: Vec3f = (0.0, 0.0, 0.0)
    ) -> bool:
        """The end-effector now, in the world and in the body (measured joints), and the torque residual."""
        if self._press_nm2 > 0.0 and tau_nm[0] ** 2 + tau_nm[1] ** 2 + tau_nm[2] ** 2 > self._press_nm2:
            self.pressed = True
            return True
        if self._lag_m <= 0.0:
            return False
        p_b, ob, db = p_ee_body_m, self._origin_b, self._dir_b
        extended = (p_b[0] - ob[0]) * db[0] + (p_b[1] - ob[1]) * db[1] + (p_b[2] - ob[2]) * db[2]
        if self.still_since_s is None or math.dist(p_ee_world_m, self.still_at_world_m) > self._still_m:
            self.still_since_s, self.still_at_world_m = t_s, p_ee_world_m
            self.extension_at_still_m = extended
            return False
        lag = extended - self.extension_at_still_m
        return lag >= self._lag_m and t_s - self.still_since_s >= self._hold_s
