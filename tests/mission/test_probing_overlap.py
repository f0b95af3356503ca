"""The search's free-air moves overlap the moves before them (mission/probing.py, `_command_skip`).

One step lower, an arm's stroke begins past the part of its last stroke known to be free air. It is sent
there while the vehicle steps down (the first arm of the level) or while the arm before it goes back to
its start (the second), so the stroke waits only for the settle time. A no-roof search on the fakes, with
and without those early commands.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.mission import probing
from uamflight.mission.runner import Mission


def _search(
    vehicle: VehicleConfig, mission: MissionConfig, early: bool, mp: pytest.MonkeyPatch
) -> dict[str, Any]:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    sent: dict[str, float] = {}  # per arm, the vehicle's down when its skip was last sent [m]
    # (arm, how long the skip took [s], how far the vehicle went down since its skip was sent [m])
    skips: list[tuple[str, float, float | None]] = []
    command_skip = probing.Prober._command_skip
    skip = probing.Prober._skip_free_air

    def watch_command(self: probing.Prober, arm: str, depth: float, free_air: dict[str, Any]) -> None:
        if arm in free_air:
            sent[arm] = w.flight.pos_ned_m[2]
        if early:
            command_skip(self, arm, depth, free_air)  # type: ignore[arg-type]

    async def watch_skip(self: probing.Prober, arm: str, *a: float) -> None:
        t0, down = w.clock.now(), w.flight.pos_ned_m[2]
        was = sent.pop(arm, None)
        await skip(self, arm, *a)  # type: ignore[arg-type]
        skips.append((arm, w.clock.now() - t0, None if was is None else down - was))

    mp.setattr(probing.Prober, "_command_skip", watch_command)
    mp.setattr(probing.Prober, "_skip_free_air", watch_skip)
    w.run_until_complete(m.run, max_s=900.0)
    mp.undo()
    return {"reason": m.result.reason, "skips": skips, "t_end": w.clock.now()}


def test_the_next_arm_is_on_its_way_while_the_vehicle_steps_down_and_the_other_arm_goes_back(
    vehicle: VehicleConfig, mission: MissionConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    early = _search(vehicle, mission, True, monkeypatch)
    late = _search(vehicle, mission, False, monkeypatch)
    assert early["reason"] == late["reason"] == "no_roof"
    assert len(early["skips"]) == len(late["skips"]) >= 4
    step = mission.search.step_down_m
    went = [d for _, _, d in early["skips"]]
    # Every skip sent ahead: one step higher (before the step down) or at its own level (while the arm
    # before it went back).
    assert all(d is not None for d in went), early["skips"]
    assert any(abs(d - step) < 0.01 for d in went) and any(abs(d) < 0.01 for d in went), went
    settle = probing.FREE_AIR_SETTLE_S
    # Sent while the arm before it went back, the skip only settles; sent when its turn comes, the arm
    # has the whole way to go. Sent before the step down, it has the step's time less to go (the fakes
    # step down 0.1 m in 0.1 s; the SITL's position loop takes about 1.2 s, the whole skip).
    for (_, dt, d), (_, dt_late, _) in zip(early["skips"], late["skips"], strict=True):
        assert dt_late > settle + 0.3
        assert dt < (settle + 0.15 if abs(d) < 0.01 else dt_late - 0.05), (early["skips"], late["skips"])
    assert early["t_end"] < late["t_end"] - len(early["skips"]) * 0.3
