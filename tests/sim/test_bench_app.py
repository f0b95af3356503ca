"""`uamflight bench app`'s measurement (uamflight_sim.wire.bench_app): the app's CPU by thread from /proc
and os.wait4, on one short flight of `uamflight run` against `sitl serve`. Its numbers are a benchmark's,
not asserted here; what is asserted is that they are measured and add up."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

from uamflight_sim.wire.bench_app import fly_once, thread_cpu_s


def test_thread_cpu_names_every_thread_and_counts_a_busy_one() -> None:
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            pass

    t = threading.Thread(target=spin, name="spinner")
    t.start()
    try:
        before = thread_cpu_s(os.getpid())
        time.sleep(0.5)
        after = thread_cpu_s(os.getpid())
    finally:
        stop.set()
        t.join()
    assert os.getpid() in after and len(after) >= 2
    gained = {tid: after[tid][1] - before.get(tid, ("", 0.0))[1] for tid in after}
    assert max(gained.values()) > 0.05  # the spinner burned CPU in half a second
    assert thread_cpu_s(2**22 + 7) == {}  # no such process: nothing, no error


@pytest.mark.sitl
@pytest.mark.slow
@pytest.mark.alone  # real time: the world and the app
@pytest.mark.parametrize(
    ("link", "event_loop"), [("udp", "asyncio"), ("serial", "asyncio"), ("udp", "uvloop")]
)
def test_one_short_flight_is_measured_whole(tmp_path: Path, link: str, event_loop: str) -> None:
    """Over the world's UDP, and over a serial line (a pty relay: the drone's TELEM2 UART), where the
    app owns the line and frames it itself (backends/mavsdk/serial_link.py); and on uvloop."""
    profiled = link == "udp" and event_loop == "asyncio"
    r = fly_once(tmp_path, full=True, quick=True, link=link, event_loop=event_loop, loop_profile=profiled)
    assert r["link"] == link and r["event_loop"] == event_loop
    assert r["exit_code"] == 0 and r["stopped_by_bench"]  # SIGTERM in the air: flies home, exit 0
    assert 0.0 < r["cpu_fraction"] < 2.0 and r["wall_s"] > 30.0
    threads = r["threads_cpu_s"]
    assert "main (asyncio loop)" in threads and len(threads) >= 3
    # The /proc samples stop up to 0.5 s before the exit: a little under what wait4 counts, never over.
    assert 0.8 * r["cpu_s"] <= sum(threads.values()) <= r["cpu_s"] + 0.05
    # ru_maxrss and /proc's VmRSS count pages a little differently (seen: 81.18 against 81.40 MB).
    assert r["rss_peak_mb"] + 1.0 >= (r["rss_end_mb"] or 0.0) > 20.0
    assert (tmp_path / "logs").is_dir()  # the full run writes its flight log
    g = r["gyro"]  # the app's own figures, from its log
    assert g is not None and g["gyro_samples"] > 5000
    assert 0 <= g["gyro_latency_p50_us"] <= g["gyro_latency_p99_us"] <= g["gyro_latency_max_us"]
    assert g["gyro_gap_max_us"] > 0
    assert g["gyro_gap_end_ms"] / 1e3 <= time.monotonic()  # a time on the shared monotonic clock
    h = r["host"]  # the host-stall meter ran beside it and reported
    assert h is not None and h["stall_max_ms"] >= 0.0 and len(h["worst"]) <= 10
    assert r["gyro_gap_on_host_stall"] in (True, False)
    lp = r["loop_profile"]
    if not profiled:
        assert lp is None
        return
    # the loop's CPU by component: each of the drone's parts took some, and they add up to the thread's
    comps = lp["components"]
    for part in ("servo bus", "autopilot link", "pipeline", "mission", "telemetry and log"):
        assert comps[part]["cpu_s"] > 0.0 and comps[part]["calls"] > 0, part
    assert sum(c["share"] for c in comps.values()) == pytest.approx(1.0, abs=1e-6)
    assert (
        0.5 * threads["main (asyncio loop)"]
        <= lp["loop_thread_cpu_s"]
        <= threads["main (asyncio loop)"] + 0.5
    )


def test_the_host_stall_meter_sees_a_stopped_process() -> None:
    """SIGSTOP for 60 ms is what a host pause looks like to the meter: one stall of about that length."""
    import signal
    import subprocess
    import sys

    from uamflight_sim.wire.bench_app import _stop_meter

    meter = subprocess.Popen(
        [sys.executable, "-m", "uamflight_sim.wire.hiccup"], stdout=subprocess.PIPE, text=True
    )
    time.sleep(1.0)  # started and ticking
    meter.send_signal(signal.SIGSTOP)
    time.sleep(0.06)
    meter.send_signal(signal.SIGCONT)
    time.sleep(0.2)
    h = _stop_meter(meter)
    assert h is not None
    assert 50.0 <= h["stall_max_ms"] <= 1000.0 and h["stalls_over_20ms"] >= 1
    assert h["worst"][0][1] == h["stall_max_ms"]


def test_our_threads_carry_their_names_to_the_os() -> None:
    from uamflight.osthread import name_this_thread

    seen: list[str] = []

    def named() -> None:
        name_this_thread("uam-test-thread-with-a-long-name")
        seen.append(Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text().strip())

    t = threading.Thread(target=named)
    t.start()
    t.join()
    assert seen == ["uam-test-thread"]  # the kernel keeps 15 bytes


def test_the_floor_receives_the_flights_rates_and_counts_its_own_cpu() -> None:
    """floor.py's loop gets every datagram its source sends at the asked rates and runs the bus cycle;
    what it costs is this host's (a benchmark's figure, not asserted beyond being measured)."""
    from uamflight_sim.wire.bench_app import measure_floor
    from uamflight_sim.wire.floor import RATES_HZ

    r = measure_floor(3.0)
    asked = sum(hz for hz, _ in RATES_HZ.values())
    assert r["datagram_rate_asked_per_s"] == asked
    assert 0.8 * asked <= r["datagrams_per_s"] <= 1.1 * asked
    assert 50.0 <= r["bus_cycles_per_s"] <= 101.0  # 100 Hz, less what a loaded host's stalls cost
    assert 0.0 < r["cpu_fraction"] < 1.0 and r["wall_s"] >= 3.0


def test_a_real_result_prints_as_the_text_report(capsys: pytest.CaptureFixture[str]) -> None:
    """What `uamflight bench app` prints without --json, from a real run's JSON (tests/data/README.md)."""
    import json

    from uamflight_sim.wire.bench_app import print_report

    data = Path(__file__).parents[1] / "data" / "bench_app_result.json"
    print_report(json.loads(data.read_text()))
    out = capsys.readouterr().out
    assert "bare (no log, no telemetry): 19.4 % of a core over 84 s (landed)" in out
    assert "the loop's CPU by component" in out and "servo bus" in out and "autopilot link" in out
    assert "floor (one asyncio loop" in out and "1.97x the floor" in out
    assert "uvloop: 0.95x asyncio's CPU (the pair)" in out
