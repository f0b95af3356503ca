"""The companion-fault injector (`uamflight_sim.wire.companion`) on its own: each fault does what it
says, at the moment it says, against a recording world (the wire runs: tests/e2e/test_companion_faults.py).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import time
from pathlib import Path
from typing import Any

import pytest
from pydantic import TypeAdapter

from uamflight.telemetry.log import FlightLog
from uamflight_sim.wire.companion import (
    CompanionFault,
    Injector,
    World,
    _cap_log_writer,
    point_link,
    writer_pids,
)

FAULTS = TypeAdapter(list[CompanionFault])


class _World:
    """Records the requests the injector makes of the world, with the loop time of each."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, str, dict[str, Any]]] = []

    async def request(self, cmd: str, **kw: Any) -> Any:
        self.calls.append((asyncio.get_running_loop().time(), cmd, kw))
        return "/dev/pts/77" if cmd == "servo_plug" else {}


async def _inject(faults: list[dict[str, Any]], link: Path | None = None, fly_s: float = 1.0) -> Any:
    rec = _World()
    inj = Injector(FAULTS.validate_python(faults), World(rec.request, link))
    await inj.before_flight()
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    async with asyncio.TaskGroup() as tg:
        task = tg.create_task(inj.run())
        inj.on_phase("takeoff", t0)
        await asyncio.sleep(0.05)
        inj.on_phase("probe", loop.time())
        inj.on_phase("probe", loop.time() + 5.0)  # a phase's first start is the one that counts
        await asyncio.sleep(fly_s)
        task.cancel()
    return inj, rec, t0


async def test_a_loop_stall_blocks_the_loop_for_its_duration_after_its_phase() -> None:
    loop = asyncio.get_running_loop()
    gaps: list[float] = []

    async def ticker() -> None:
        last = loop.time()
        while True:
            await asyncio.sleep(0.01)
            gaps.append(loop.time() - last)
            last = loop.time()

    t = asyncio.create_task(ticker())
    inj, _, t0 = await _inject([{"kind": "loop_stall", "phase": "probe", "after_s": 0.1, "duration_s": 0.3}])
    t.cancel()
    (done,) = inj.done
    assert done.kind == "loop_stall" and done.end_s is not None
    assert done.start_s - t0 >= 0.15 - 1e-3  # the probe began at t0 + 0.05, then after_s 0.1
    assert done.end_s - done.start_s >= 0.3 and max(gaps) >= 0.3  # the loop itself stood still


async def test_an_outage_cuts_the_link_and_brings_it_back_and_loss_is_set_before_the_flight() -> None:
    inj, rec, _ = await _inject(
        [
            {"kind": "mavlink_loss", "rate": 0.3},
            {"kind": "mavlink_outage", "phase": "probe", "after_s": 0.0, "duration_s": 0.2},
        ]
    )
    cmds = [(c, kw) for _, c, kw in rec.calls]
    assert cmds == [("loss", {"rate": 0.3}), ("link", {"up": False}), ("link", {"up": True})]
    down, up = rec.calls[1][0], rec.calls[2][0]
    assert up - down >= 0.2
    assert [d.kind for d in inj.done] == ["mavlink_loss", "mavlink_outage"]


async def test_an_outage_cut_short_by_the_flights_end_still_restores_the_link() -> None:
    _, rec, _ = await _inject(
        [{"kind": "mavlink_outage", "phase": "probe", "after_s": 0.0, "duration_s": 30.0}], fly_s=0.2
    )
    assert [kw for _, c, kw in rec.calls if c == "link"] == [{"up": False}, {"up": True}]


async def test_an_unplugged_adapter_comes_back_behind_the_same_symlink(tmp_path: Path) -> None:
    link = tmp_path / "ttyUSB-servos"
    point_link(link, "/dev/pts/1")
    inj, rec, _ = await _inject(
        [{"kind": "servo_unplug", "phase": "probe", "after_s": 0.0, "duration_s": 0.2}], link
    )
    assert [c for _, c, _ in rec.calls] == ["servo_unplug", "servo_plug"]
    assert os.readlink(link) == "/dev/pts/77" and "replugged" in inj.done[0].note
    assert not link.with_name(link.name + ".new").exists()


async def test_a_fault_whose_phase_never_comes_is_never_injected() -> None:
    inj, rec, _ = await _inject([{"kind": "servo_unplug", "phase": "land", "duration_s": 1.0}], fly_s=0.1)
    assert inj.done == [] and rec.calls == []


async def test_a_cpu_hog_runs_its_processes_and_leaves_none_behind() -> None:
    inj, _, _ = await _inject(
        [{"kind": "cpu_hog", "phase": "probe", "after_s": 0.0, "duration_s": 0.5, "processes": 2}]
    )
    assert inj.done[0].note == "2 busy processes" and inj.done[0].end_s is not None
    assert not _hogs_left()


def _hogs_left() -> list[int]:
    out = []
    for k in Path(f"/proc/{os.getpid()}/task").glob("*/children"):
        for pid in k.read_text().split():
            with contextlib.suppress(OSError):  # gone since the listing
                if b"while True: pass" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    out.append(int(pid))
    return out


def test_the_log_writer_is_found_and_capped_mid_flight(tmp_path: Path) -> None:
    """`log_full` during the flight: the writer's file-size limit becomes what it has written, so its next
    chunk fails with EFBIG; the log stays readable to its last chunk and counts the rest."""
    path = tmp_path / "flight.mcap"
    log = FlightLog(path, chunk_size_bytes=4096, batch_records=100, queue_depth=100_000)
    log.start()
    try:
        deadline = time.monotonic() + 10.0
        while not writer_pids() and time.monotonic() < deadline:  # until the child has exec'd
            time.sleep(0.01)
        assert writer_pids() == [log.writer_pid]
        for k in range(5_000):
            log.write_gyro(k * 0.004, (float(k), 0.0, 0.0))
        deadline = time.monotonic() + 10.0
        while path.stat().st_size == 0 and time.monotonic() < deadline:
            for k in range(500):
                log.write_gyro(k * 0.004, (0.0, 0.0, 0.0))
            time.sleep(0.05)
        assert "capped" in _cap_log_writer()
        for k in range(20_000):
            log.write_gyro(k * 0.004, (0.0, 0.0, 0.0))
    finally:
        log.stop(timeout_s=30.0)
    st = log.stats
    assert st.write_error == "EFBIG" and st.unwritten > 0 and st.written > 0


def test_no_writer_no_cap() -> None:
    assert _cap_log_writer() == "no log writer running"


@pytest.mark.parametrize("target", ["/dev/pts/3", "/dev/pts/4"])
def test_point_link_replaces_an_existing_link(tmp_path: Path, target: str) -> None:
    link = tmp_path / "l"
    point_link(link, "/dev/pts/0")
    point_link(link, target)
    assert os.readlink(link) == target


async def test_the_flooder_is_refused_query_by_query_by_a_real_publisher(tmp_path: Path) -> None:
    """`uamflight_sim.wire.flood` against a real TelemetryPublisher on loopback: every query it sends
    (forged, unsigned, malformed, oversized) is answered with a refusal and counted by the vehicle."""
    import json
    import sys

    from uamflight.config.app import TelemetryConfig
    from uamflight.telemetry.zenoh import TelemetryPublisher
    from uamflight_sim.wire.process import free_tcp_port

    stations = tmp_path / "ground_stations.txt"
    stations.write_text("gs-lab:" + "t" * 32 + "\n")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    cfg = TelemetryConfig(enabled=True, listen=(endpoint,), ground_stations_file=str(stations))
    async with TelemetryPublisher("v7", cfg) as tp:
        args = [
            "--connect",
            endpoint,
            "--prefix",
            "uam/v7",
            "--rate",
            "400",
            "--duration",
            "1",
            "--oversized",
        ]
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "uamflight_sim.wire.flood", *args, stdout=asyncio.subprocess.PIPE
        )
        async with asyncio.timeout(30.0):
            out, _ = await proc.communicate()
        report = json.loads(out.decode().strip().splitlines()[-1])
        assert proc.returncode == 0 and report["seconds"] < 1.5  # it ends on time, behind or not
        assert 0 < report["sent"] <= 401 and report["replies"] == report["sent"] == report["refused"]
        assert tp.stats.commands_refused == report["sent"] and tp.stats.commands_handled == 0


def test_the_soak_verdict_measures_from_the_settled_sample() -> None:
    from uamflight_sim.wire.companion import Sample
    from uamflight_sim.wire.soak import verdict

    flat = [Sample(60.0 * k, 80.0 + (5.0 if k == 0 else 0.01 * k), 35, 13, 12) for k in range(30)]
    v = verdict(flat, settle_s=600.0)
    assert v["judged"] and v["met"] and v["rss_growth_mb"] == pytest.approx(0.19)
    leaking = [Sample(60.0 * k, 80.0 + 0.6 * k, 35 + k // 10, 13, 12) for k in range(30)]
    v = verdict(leaking, settle_s=600.0)
    assert not v["met"] and v["rss_growth_mb"] == pytest.approx(11.4) and v["fds"][:2] == [36, 37]
    assert verdict(flat[:5], settle_s=600.0)["judged"] is False


def test_the_soak_refuses_bad_arguments_without_flying(capsys: pytest.CaptureFixture[str]) -> None:
    from uamflight_sim.wire.soak import main

    assert main(["--minutes", "0"]) == 2 and main(["--sample-s", "0.1"]) == 2
    assert "--minutes must be within" in capsys.readouterr().err


async def test_the_sampler_reads_this_process() -> None:
    from uamflight_sim.wire.companion import Sample, Watch

    got: list[Sample] = []
    w = Watch(0.01, [], got.append)
    task = asyncio.create_task(w.run())
    await asyncio.sleep(0.05)
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task
    assert len(got) >= 2 and got == w.samples
    s = got[-1]
    assert s.rss_mb > 10.0 and s.fds > 3 and s.threads >= 1 and s.tasks >= 1


def test_the_soak_world_outlives_the_soak() -> None:
    """The first 2-hour soak: the world ended at its scenario's default 600 s of sim time, 10 minutes into
    the hover, and took the servo port and the autopilot with it."""
    from uamflight_sim.scenario import Scenario
    from uamflight_sim.wire.soak import soak_sim_time_s

    for minutes in (0.5, 6.0, 120.0, 240.0):
        t = soak_sim_time_s(minutes)
        assert t > minutes * 60.0 + 300.0  # the hover, plus a mission's take-off, probing and way home
        assert Scenario.from_slope(20.6, 90.0, max_sim_time_s=t).max_sim_time_s == t  # within its bound
