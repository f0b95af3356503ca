"""The search's moves through known free air (`search.skip_free_air`, mission/probing.py).

One search step lower, an arm's stroke that found nothing is free air but for its last part: the arm
moves there at servo speed (sent ahead, while the vehicle steps down or the arm before it goes back) and
strokes slowly only from there. A move that does not get there was not in free air: the arm goes back to
its stroke start and strokes the whole way.
"""

from __future__ import annotations

from uamflight.config import ArmSide, MissionConfig
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.vehicle_io import VehicleIO
from uamflight.ports import Vec3

# After the fast move through free air: the body's reaction to it dies out before the detector listens.
FREE_AIR_SETTLE_S = 0.3
#: A search step (0.1 m) or a move through known free air takes 1-2 s; one that has not arrived in this
#: long is held up: an arm rests on what its last stroke did not feel (on a trapezoidal flank the sphere
#: can slide along the roof with too little force for either channel), so the free air was not.
HELD_UP_S = 8.0

#: Per arm, its last stroke without a touch: (search depth [m], how far along it it went [m]).
FreeAir = dict[ArmSide, tuple[float, float]]


class FreeAirMoves:
    def __init__(self, io: VehicleIO, arms: ArmMotion, cfg: MissionConfig) -> None:
        self._io, self._arms, self._cfg = io, arms, cfg

    def end(self, arm: ArmSide, depth: float, depth_then: float, went_m: float) -> Vec3 | None:
        """Where `arm`'s slow stroke at `depth` begins, past the part of it known to be free air.

        Its last stroke, `depth - depth_then` higher, went `went_m` along the probing direction d without
        a touch. One step lower the same stroke's point at s is that stroke's point at s + step / d_z
        (and 0.02 m aside per 0.1 m step), so for a plane roof s up to went_m - step / d_z is free air;
        the slow stroke begins `free_air_margin_m` before that. None: no part worth skipping."""
        search = self._cfg.search
        d = self._arms.probe_direction(arm)
        step = depth - depth_then
        if not search.skip_free_air or step <= 0.0 or d[2] <= 0.1:
            return None
        free_m = went_m - step / d[2] - search.free_air_margin_m
        if free_m < 0.02:
            return None
        s = self._cfg.probing.start_body_m[arm]
        return (s[0] + free_m * d[0], s[1] + free_m * d[1], s[2] + free_m * d[2])

    def send(self, arm: ArmSide, depth: float, free_air: FreeAir) -> None:
        """Send `arm` on its way to where its stroke at `depth` begins (`skip` waits for it)."""
        if arm not in free_air:
            return
        p = self.end(arm, depth, *free_air[arm])
        q = None if p is None else self._arms.ik(arm, p)
        if q is not None:
            self._arms.command(arm, q)

    async def skip(self, arm: ArmSide, depth: float, free_air: FreeAir) -> None:
        """Move `arm` at servo speed through the part of its stroke known to be free air. Held up on the
        way (it was not free), it goes back to its stroke start, and strokes from there."""
        p = self.end(arm, depth, *free_air[arm])
        if p is None:
            return
        try:
            await self._arms.move_ee(arm, p, HELD_UP_S)
        except TimeoutError:
            del free_air[arm]
            await self._arms.move_ee(arm, self._cfg.probing.start_body_m[arm], self._cfg.timeouts.set_arms_s)
        await self._io.wait(FREE_AIR_SETTLE_S)
