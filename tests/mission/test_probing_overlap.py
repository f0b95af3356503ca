"""The search's free-air moves overlap the moves before them (mission/free_air.py, `FreeAirMoves.send`).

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
from uamflight.mission import free_air
from uamflight.mission.arm_motion import ArmMotion
from uamflight.mission.runner import Mission
from uamflight.ports import Vec3


def _search(
    vehicle: VehicleConfig, mission: MissionConfig, early: bool, mp: pytest.MonkeyPatch
) -> dict[str, Any]:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    sent: dict[str, float] = {}  # per arm, the vehicle's down when its skip was last sent [m]
    # (arm, how long the skip took [s], how far the vehicle went down since its skip was sent [m])
    skips: list[tuple[str, float, float | None]] = []
    send = free_air.FreeAirMoves.send
    skip = free_air.FreeAirMoves.skip

    def watch_send(self: free_air.FreeAirMoves, arm: str, depth: float, known: dict[str, Any]) -> None:
        if arm in known:
            sent[arm] = w.flight.pos_ned_m[2]
        if early:
            send(self, arm, depth, known)  # type: ignore[arg-type]

    async def watch_skip(self: free_air.FreeAirMoves, arm: str, *a: Any) -> None:
        t0, down = w.clock.now(), w.flight.pos_ned_m[2]
        was = sent.pop(arm, None)
        await skip(self, arm, *a)  # type: ignore[arg-type]
        skips.append((arm, w.clock.now() - t0, None if was is None else down - was))

    mp.setattr(free_air.FreeAirMoves, "send", watch_send)
    mp.setattr(free_air.FreeAirMoves, "skip", watch_skip)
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
    settle = free_air.FREE_AIR_SETTLE_S
    # Sent while the arm before it went back, the skip only settles; sent when its turn comes, the arm
    # has the whole way to go. Sent before the step down, it has the step's time less to go (the fakes
    # step down 0.1 m in 0.1 s; the SITL's position loop takes about 1.2 s, the whole skip).
    for (_, dt, d), (_, dt_late, _) in zip(early["skips"], late["skips"], strict=True):
        assert dt_late > settle + 0.3
        assert dt < (settle + 0.15 if abs(d) < 0.01 else dt_late - 0.05), (early["skips"], late["skips"])
    assert early["t_end"] < late["t_end"] - len(early["skips"]) * 0.3


def test_a_step_down_held_up_by_an_arm_sends_the_arms_back_and_strokes_the_whole_way(
    vehicle: VehicleConfig, mission: MissionConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An arm sent into what its last stroke did not feel rests on it: the vehicle cannot step down."""
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    held: list[float] = []  # while set: the vehicle's lowest down [m]
    events: list[tuple[str, float]] = []
    send, skip, move_ee = free_air.FreeAirMoves.send, free_air.FreeAirMoves.skip, ArmMotion.move_ee
    step = w.flight.step

    def held_send(self: free_air.FreeAirMoves, arm: str, depth: float, known: dict[str, Any]) -> None:
        if arm in known and not events:  # the first one sent during a step down rests on the roof
            held.append(w.flight.pos_ned_m[2])
            events.append(("held", w.clock.now()))
        send(self, arm, depth, known)  # type: ignore[arg-type]

    async def watch_move(self: ArmMotion, side: str, p: Vec3, timeout_s: float) -> None:
        if held and p == mission.probing.start_body_m[side]:  # type: ignore[index]
            held.clear()  # off the roof again
            events.append(("back", w.clock.now()))
        await move_ee(self, side, p, timeout_s)  # type: ignore[arg-type]

    async def watch_skip(self: free_air.FreeAirMoves, arm: str, depth: float, known: dict[str, Any]) -> None:
        events.append(("skip", w.clock.now()))
        await skip(self, arm, depth, known)  # type: ignore[arg-type]

    def held_step(t_s: float, dt_s: float) -> None:
        step(t_s, dt_s)
        if held:
            p = w.flight.pos_ned_m
            w.flight.pos_ned_m = (p[0], p[1], min(p[2], held[0]))

    monkeypatch.setattr(free_air.FreeAirMoves, "send", held_send)
    monkeypatch.setattr(free_air.FreeAirMoves, "skip", watch_skip)
    monkeypatch.setattr(ArmMotion, "move_ee", watch_move)
    monkeypatch.setattr(w.flight, "step", held_step)
    w.run_until_complete(m.run, max_s=900.0)
    assert m.result.reason == "no_roof"  # the search went on to its depth
    kinds = [k for k, _ in events]
    assert kinds[:2] == ["held", "back"], events
    assert events[1][1] - events[0][1] >= free_air.HELD_UP_S  # it waited that long, then gave up
    # That level's first stroke begins at the start (no skip: nothing is free air there any more); the
    # next level skips again.
    assert "skip" in kinds[2:]
