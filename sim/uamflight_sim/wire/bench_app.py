"""`uamflight bench app`: what `uamflight run` costs on this computer, flying the wire-level world.

The drone's own composition root (MAVSDK to the PX4-like world on UDP, the Feetech driver on the
servo pty, RealClock) flies the whole mission against `uamflight sitl serve`: bare (no flight log, no
telemetry), full (the flight log and Zenoh telemetry on, as on the drone), and bare again with the samples
through MAVSDK's callbacks (`flight.sample_path: mavsdk`) instead of the app's own decoding (`direct`, the
default), so `direct_sample_path_cpu_ratio` compares the two in one run; and a pair flown at the same time,
bare on asyncio and bare on uvloop (`event_loop`), each against its own world: `uvloop_cpu_ratio` is
theirs, since a pair shares the host's drift (docs/cost.md: +-30 % between flights minutes apart), which
sequential flights do not. Per run:
- `cpu_fraction`: the app's user + system CPU seconds (os.wait4 of its process) per wall second from
  its start to its exit (share of one core);
- `threads_cpu_s`: that CPU split by OS thread, sampled from /proc every 0.5 s (the last sample before
  the exit): the main thread runs the asyncio loop (mission, pipeline, servo bus, MAVSDK's Python side);
  uam-telemetry and uam-executor are ours, app-/net-/acc-N Zenoh's, and what keeps the interpreter's
  name MAVSDK's C++ core; uam-flightlog is the flight log's writer, a child process (counted in
  `cpu_fraction` too: os.wait4 includes the children the app waited for);
- `loop_profile` (the bare flight only; None on the others): the asyncio loop's own CPU split by
  component -- servo bus, autopilot link, pipeline, mission, telemetry and log, the loop itself
  (uamflight.debug.loop_profile, `uamflight run --debug-loop-profile`); its timing is in that flight's
  `cpu_fraction` (docs/cost.md measures what it adds);
- `rss_peak_mb` (ru_maxrss) and `rss_end_mb` (VmRSS at the last sample);
- the world's verdict (`landed`: the vehicle rests on the roof, disarmed);
- `gyro`: the app's own figures of the gyro sample's path (its last log line): from the sample's time
  (the autopilot's, mapped onto the app's clock by the backend at its fastest-seen delay, so the floor of
  the transport delay is not in it) to its observer update, p50 / p99 / max, and the longest gap
  between two updates [us].
- `host`: a host-stall meter beside the flight (uamflight_sim.wire.hiccup): its longest oversleep of a
  1 ms sleep and the worst ten; `gyro_gap_on_host_stall` says whether the longest gyro gap ended with
  one of them (the whole host paused, the app with it: not the app's own stall).
`floor_cpu_fraction`: one asyncio loop doing only the I/O of a flight at its rates (uamflight_sim.wire.floor:
the autopilot's datagrams received, the 100 Hz bus cycle on a pty, the setpoints sent), measured beside
the pair for FLOOR_S; `pair_asyncio_over_floor` says how far above what the loop itself costs the app is.
`reference_loop_s` is this host's pure-Python speed (a 10-million-iteration `for` loop with an addition;
about 2.5 s where the issue's "before" figure was measured), so that hosts can be compared.
`--quick` stops each flight with SIGTERM 40 s after its start (it flies home): the same split, less precise.
`--link serial` flies them all over a serial line (a pty relay in its own process, uamflight_sim.wire.
serial_relay, standing for TELEM2 on a UART): `direct` is then serial_link.py's framer.
The world itself runs in another process and is not counted. Nothing here is an assertion: exit 0
when both flights ended with exit code 0.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from uamflight.app import GYRO_PATH_KEYS, GYRO_PATH_LOG
from uamflight_sim.wire.served import UAMFLIGHT, start_served_world, wire_app_config

REFERENCE_LOOP_N = 10_000_000
SAMPLE_S = 0.5
QUICK_STOP_S = 40.0
#: The floor (floor.py) is measured beside the pair's flights from this far into them, for this long [s]:
#: past take-off, inside the mission (a quick flight is stopped at QUICK_STOP_S).
FLOOR_START_S, FLOOR_S, FLOOR_S_QUICK = 15.0, 50.0, 15.0
FLIGHT_LIMIT_S = 600.0
HOST_STALL_MATCH_S = 0.010
_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
MAIN = "main (asyncio loop)"
# Our own threads name themselves (uam-*, uamflight.osthread); Zenoh's runtime threads have theirs
# (app-N, net-N, acc-N, ...). What is left with the interpreter's name is MAVSDK's C++ core.
UNNAMED = {"python": "python (MAVSDK C++ core)", "python3": "python (MAVSDK C++ core)"}


def reference_loop_s() -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(REFERENCE_LOOP_N):
        x += i
    return time.perf_counter() - t0


def thread_cpu_s(pid: int, depth: int = 1) -> dict[int, tuple[str, float]]:
    """tid -> (thread name, user + system CPU seconds) of every thread of `pid` now, and of its child
    processes' (the flight log's writer process, named uam-flightlog)."""
    out: dict[int, tuple[str, float]] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    children: list[int] = []
    for tid in tids:
        try:
            stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
            if depth > 0:
                children += [int(c) for c in Path(f"/proc/{pid}/task/{tid}/children").read_text().split()]
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) * _TICK_S)  # utime, stime
    for child in children:
        out.update(thread_cpu_s(child, depth - 1))
    return out


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _gyro_path(app_log: str) -> dict[str, int] | None:
    """The app's own gyro path figures (its last log line of them; None if it flew none)."""
    pattern = GYRO_PATH_LOG.replace("%d", r"(\d+)")
    found = re.findall(pattern, app_log)
    if not found:
        return None
    return {k: int(v) for k, v in zip(GYRO_PATH_KEYS, found[-1], strict=True)}


def _stop_meter(meter: subprocess.Popen[str]) -> dict[str, Any] | None:
    meter.send_signal(signal.SIGTERM)
    try:
        out, _ = meter.communicate(timeout=10.0)
        return dict(json.loads(out))
    except (subprocess.TimeoutExpired, json.JSONDecodeError):
        meter.kill()
        meter.communicate()
        return None


def _gap_on_host_stall(gyro: dict[str, int] | None, host: dict[str, Any] | None) -> bool | None:
    """Whether the longest gyro gap ended with (within 10 ms after) one of the host's worst stalls."""
    if gyro is None or host is None:
        return None
    end_s = gyro["gyro_gap_end_ms"] / 1e3
    return any(0.0 <= end_s - t_s <= HOST_STALL_MATCH_S for t_s, _ms in host["worst"])


def _start_relay(port: int) -> tuple[subprocess.Popen[str], str]:
    """The serial relay in its own process (its cost not the app's); its pty."""
    relay = subprocess.Popen(
        [sys.executable, "-m", "uamflight_sim.wire.serial_relay", "--port", str(port)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert relay.stdout is not None
    return relay, str(json.loads(relay.stdout.readline())["pty"])


def fly_once(
    directory: Path,
    *,
    full: bool,
    quick: bool,
    sample_path: str = "direct",
    link: str = "udp",
    event_loop: str = "asyncio",
    loop_profile: bool = False,
) -> dict[str, Any]:
    """One mission of `uamflight run` against a fresh world; its cost and the world's verdict.
    `loop_profile`: the app times its loop's callbacks by component (uamflight.debug.loop_profile)."""
    directory.mkdir(parents=True, exist_ok=True)
    world = start_served_world(directory)
    relay: subprocess.Popen[str] | None = None
    proc: subprocess.Popen[bytes] | None = None
    meter = subprocess.Popen(
        [sys.executable, "-m", "uamflight_sim.wire.hiccup"], stdout=subprocess.PIPE, text=True
    )
    host = None
    try:
        logs = directory / "logs" if full else None
        flight: dict[str, object] = {"sample_path": sample_path}
        if link == "serial":
            relay, pty = _start_relay(world.port)
            flight["url"] = f"serial://{pty}:921600"
        config = wire_app_config(
            directory, world, log_dir=logs, telemetry=full, flight=flight, app={"event_loop": event_loop}
        )
        log_path = directory / "app.log"  # a file, not a pipe: nobody reads a pipe while it flies
        profile_path = directory / "loop-profile.json"
        cmd = [*UAMFLIGHT, "run", "--config", str(config)]
        if loop_profile:
            cmd += ["--debug-loop-profile", str(profile_path)]
        t0 = time.monotonic()
        with log_path.open("w") as app_log:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=app_log)
        threads: dict[int, tuple[str, float]] = {}
        rss_end = None
        stopped = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            threads.update(thread_cpu_s(proc.pid))
            rss_end = _rss_mb(proc.pid) or rss_end
            elapsed = time.monotonic() - t0
            if quick and not stopped and elapsed > QUICK_STOP_S:
                proc.send_signal(signal.SIGTERM)
                stopped = True
            if elapsed > FLIGHT_LIMIT_S:
                proc.kill()
            time.sleep(SAMPLE_S)
        wall = time.monotonic() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4: Popen must not wait again
        err = log_path.read_text()
        truth = world.stop()
        host = _stop_meter(meter)
    finally:
        if meter.poll() is None:
            meter.kill()
            meter.communicate()
        if proc is not None and proc.returncode is None:  # interrupted while it flew: not left behind
            proc.kill()
            proc.wait()
        if relay is not None:
            relay.send_signal(signal.SIGTERM)
            try:
                relay.communicate(timeout=10.0)
            except subprocess.TimeoutExpired:
                relay.kill()
                relay.communicate()
        world.kill()
    cpu = usage.ru_utime + usage.ru_stime
    gyro = _gyro_path(err)
    by_name: dict[str, float] = defaultdict(float)
    for tid, (name, cpu_s) in threads.items():
        by_name[MAIN if tid == proc.pid else UNNAMED.get(name, name)] += cpu_s
    return {
        "log_and_telemetry": full,
        "sample_path": sample_path,
        "link": link,
        "event_loop": event_loop,
        "exit_code": proc.returncode,
        # the app's stderr ends here when it did not exit 0 (seen once: -6, SIGABRT, after "mission landed")
        "app_log_tail": err[-4000:] if proc.returncode != 0 else None,
        "landed": bool(truth["final"]["resting_on_roof"]),
        "stopped_by_bench": stopped,
        "wall_s": wall,
        "cpu_s": cpu,
        "cpu_fraction": cpu / wall,
        "threads_cpu_s": dict(sorted(by_name.items(), key=lambda kv: -kv[1])),
        "rss_peak_mb": usage.ru_maxrss / 1024.0,
        "rss_end_mb": rss_end,
        "world_slip_s": truth["pacing"]["slip_s"],
        "world_max_lag_s": truth["pacing"]["max_lag_s"],
        "gyro": gyro,
        "host": host,
        "gyro_gap_on_host_stall": _gap_on_host_stall(gyro, host),
        "loop_profile": json.loads(profile_path.read_text()) if profile_path.exists() else None,
    }


def measure_floor(seconds: float, delay_s: float = 0.0) -> dict[str, Any]:
    """floor.py's measurement in its own process (its CPU is its own), after `delay_s`."""
    time.sleep(delay_s)
    out = subprocess.run(
        [sys.executable, "-m", "uamflight_sim.wire.floor", "--seconds", str(seconds)],
        capture_output=True,
        text=True,
        timeout=seconds + 60.0,
        check=True,
    )
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def print_report(out: dict[str, Any]) -> None:
    """The bench's result (`run_bench`'s JSON) as text."""
    runs = out["runs"]
    bare, pair_asyncio, uv, full, via_mavsdk = (
        runs[k] for k in ("bare", "pair_asyncio", "pair_uvloop", "full", "bare_via_mavsdk")
    )
    floor = out["floor"]
    ref = out["reference_loop_s"]
    print(f"reference loop: {ref:.2f} s (10 M iterations)")
    labelled = (
        ("bare (no log, no telemetry)", bare),
        ("pair, at once: bare on asyncio", pair_asyncio),
        ("pair, at once: bare on uvloop (event_loop: uvloop)", uv),
        ("full (log + telemetry)", full),
        ("bare, samples through MAVSDK (sample_path: mavsdk)", via_mavsdk),
    )
    for label, r in labelled:
        verdict = "landed" if r["landed"] else f"exit {r['exit_code']}"
        print(
            f"{label}: {100 * r['cpu_fraction']:.1f} % of a core over {r['wall_s']:.0f} s ({verdict}), "
            f"RSS peak {r['rss_peak_mb']:.0f} MB"
        )
        g = r["gyro"]
        if g is not None:
            print(
                f"    gyro path: p50 {g['gyro_latency_p50_us'] / 1e3:.2f} ms, p99 "
                f"{g['gyro_latency_p99_us'] / 1e3:.2f} ms, max {g['gyro_latency_max_us'] / 1e3:.1f} ms; "
                f"longest gap {g['gyro_gap_max_us'] / 1e3:.1f} ms"
                + (" (a host stall)" if r["gyro_gap_on_host_stall"] else "")
            )
        h = r["host"]
        if h is not None:
            lag_ms = 1e3 * r["world_max_lag_s"]
            print(
                f"    host stalls: longest {h['stall_max_ms']:.1f} ms,"
                f" {h['stalls_over_10ms']} over 10 ms, {h['stalls_over_20ms']} over 20 ms;"
                f" the world's longest lag {lag_ms:.0f} ms"
            )
        for name, cpu_s in r["threads_cpu_s"].items():
            if cpu_s >= 0.005 * r["cpu_s"]:
                print(f"    {name:<24} {100 * cpu_s / r['wall_s']:5.1f} %")
        lp = r["loop_profile"]
        if lp is not None:
            print("    the loop's CPU by component (timed on its thread's clock):")
            for comp, c in lp["components"].items():
                print(f"      {comp:<50} {100 * c['share']:5.1f} %")
    print(
        f"floor (one asyncio loop doing only the I/O at the flight's rates, beside the pair):"
        f" {100 * floor['cpu_fraction']:.1f} % of a core ({floor['datagrams_per_s']:.0f} datagrams/s,"
        f" {floor['bus_cycles_per_s']:.0f} bus cycles/s); the pair's asyncio flight is"
        f" {out['pair_asyncio_over_floor']:.2f}x the floor"
    )
    print(
        f"direct sample path: {out['direct_sample_path_cpu_ratio']:.2f}x the CPU of the MAVSDK path;"
        f" log + telemetry: {out['log_telemetry_cpu_ratio']:.2f}x the bare CPU;"
        f" uvloop: {out['uvloop_cpu_ratio']:.2f}x asyncio's CPU (the pair)"
    )


def run_bench(args: argparse.Namespace) -> int:
    quick = bool(getattr(args, "quick", False))
    link = str(getattr(args, "link", "udp"))
    ref = reference_loop_s()
    with tempfile.TemporaryDirectory(prefix="uamflight-bench-app-") as tmp:
        bare = fly_once(Path(tmp) / "bare", full=False, quick=quick, link=link, loop_profile=True)
        # The pair at once (each flight waits on its own processes), and the floor beside them: all three
        # share the host's state, so their ratios are free of its drift.
        with ThreadPoolExecutor(3) as pool:
            loops = [
                pool.submit(
                    fly_once, Path(tmp) / f"pair-{loop}", full=False, quick=quick, link=link, event_loop=loop
                )
                for loop in ("asyncio", "uvloop")
            ]
            floor_job = pool.submit(measure_floor, FLOOR_S_QUICK if quick else FLOOR_S, FLOOR_START_S)
            pair_asyncio, uv = (f.result() for f in loops)
            floor = floor_job.result()
        full = fly_once(Path(tmp) / "full", full=True, quick=quick, link=link)
        via_mavsdk = fly_once(
            Path(tmp) / "bare-mavsdk", full=False, quick=quick, sample_path="mavsdk", link=link
        )
    out = {
        "reference_loop_s": ref,
        "quick": quick,
        "link": link,
        "cpu_fraction": full["cpu_fraction"],
        "cpu_fraction_bare": bare["cpu_fraction"],
        "log_telemetry_cpu_ratio": full["cpu_fraction"] / bare["cpu_fraction"],
        "cpu_fraction_bare_via_mavsdk": via_mavsdk["cpu_fraction"],
        "direct_sample_path_cpu_ratio": bare["cpu_fraction"] / via_mavsdk["cpu_fraction"],
        "cpu_fraction_pair_asyncio": pair_asyncio["cpu_fraction"],
        "cpu_fraction_pair_uvloop": uv["cpu_fraction"],
        "uvloop_cpu_ratio": uv["cpu_fraction"] / pair_asyncio["cpu_fraction"],
        # the loop's I/O alone at the flight's rates (floor.py), measured beside the pair
        "floor_cpu_fraction": floor["cpu_fraction"],
        "pair_asyncio_over_floor": pair_asyncio["cpu_fraction"] / floor["cpu_fraction"],
        "floor": floor,
        "rss_peak_mb": full["rss_peak_mb"],
        "runs": {
            "bare": bare,
            "pair_asyncio": pair_asyncio,
            "pair_uvloop": uv,
            "full": full,
            "bare_via_mavsdk": via_mavsdk,
        },
        "load_avg_1min": os.getloadavg()[0],
        "bench_process_cpu_s": resource.getrusage(resource.RUSAGE_SELF).ru_utime,
    }
    if getattr(args, "json", False):
        print(json.dumps(out, indent=2))
    else:
        print_report(out)
    return 0 if all(r["exit_code"] == 0 for r in (bare, pair_asyncio, uv, full, via_mavsdk)) else 1
