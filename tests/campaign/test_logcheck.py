"""Is a run's flight log complete: files written by the real FlightLog, then damaged (fast)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from uamflight.telemetry.log import FlightLog
from uamflight.telemetry.messages import HealthMsg, StateMsg
from uamflight_sim.campaign.logcheck import check_log

END = {"sim_time_s": 2.0}


def _state(t: float) -> StateMsg:
    return StateMsg(
        t_s=t,
        phase="done" if t >= 2.0 else "hover",
        pos_ned_m=(0.0, 0.0, -1.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        q_wxyz=(1.0, 0.0, 0.0, 0.0),
        armed=t < 2.0,
        landed=t >= 2.0,
        mode="offboard",
        battery_v=25.0,
        battery_remaining=1.0,
    )


def _log(path: Path, until_s: float = 2.0, drops: int = 0, states: bool = True) -> Path:
    with FlightLog(path, chunk_size_bytes=2048) as log:
        for k in range(int(until_s * 100) + 1):
            t = k / 100
            if states:
                log.write("state", _state(t))
            if k % 50 == 0:
                log.write("health", HealthMsg(t_s=t, log_drops=drops))
    return path


def test_a_complete_log(tmp_path: Path) -> None:
    chk = check_log(_log(tmp_path / "flight.mcap"), END)
    assert chk.complete and chk.problems == [] and chk.messages == 201 + 5
    assert chk.last_state_t_s == pytest.approx(2.0)
    # one tap period of slack: the world stopped between two samples (a run cut at max_sim_time_s)
    assert check_log(tmp_path / "flight.mcap", {"sim_time_s": 2.009}).complete


@pytest.mark.parametrize("cut", [0.5, 0.9, -3])
def test_a_cut_log_is_incomplete(tmp_path: Path, cut: float) -> None:
    data = _log(tmp_path / "full.mcap").read_bytes()
    p = tmp_path / "flight.mcap"
    p.write_bytes(data[: int(len(data) * cut)] if cut > 0 else data[: int(cut)])
    chk = check_log(p, END)
    assert not chk.complete
    assert any("unreadable after" in x or "no footer" in x for x in chk.problems), chk.problems


def test_a_corrupt_chunk_fails_its_crc(tmp_path: Path) -> None:
    p = _log(tmp_path / "flight.mcap")
    data = bytearray(p.read_bytes())
    data[len(data) // 3] ^= 0xFF
    p.write_bytes(bytes(data))
    chk = check_log(p, END)
    assert not chk.complete and "unreadable after" in chk.problems[0], chk.problems


@pytest.mark.parametrize(
    ("make", "summary", "needle"),
    [
        (lambda p: None, END, "flight.mcap: missing"),
        (lambda p: p.write_bytes(b""), END, "flight.mcap: empty"),
        (lambda p: p.write_text("not an mcap file\n" * 10), END, "unreadable after 0 messages"),
        (lambda p: _log(p, until_s=1.0), END, "last state at 1.000 s, before the run's end at 2.000 s"),
        (lambda p: _log(p, states=False), END, "no state messages"),
        (lambda p: _log(p, drops=3), END, "3 messages dropped by the log writer"),
        (_log, {"outcome": "failed", "reason": "worker_died"}, "no end time"),
    ],
)
def test_what_makes_a_log_incomplete(
    tmp_path: Path, make: Callable[[Path], object], summary: dict[str, Any], needle: str
) -> None:
    p = tmp_path / "flight.mcap"
    make(p)
    chk = check_log(p, summary)
    assert not chk.complete
    assert any(needle in x for x in chk.problems), chk.problems
