"""Wire-level SITL end to end: `uamflight sim --wire` lands through real MAVSDK and the real serial driver.

The world runs in real time in its own process; this is the drone's code path (`uamflight run`'s
mavsdk + feetech backends, RealClock, its telemetry and flight log). One run (~150 s wall) checks the
landing, the telemetry a real Zenoh subscriber on loopback receives, and the flight log. Its wall time
(~150 s) is a figure for docs/figures.md, not an assertion: `--max-wall-s` is only the hang guard.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uamflight.telemetry.ground import GroundStation, GroundStationConfig
from uamflight.telemetry.log import read_log
from uamflight.telemetry.messages import ContactMsg, LogMsg, ObserverMsg, StateMsg
from uamflight.telemetry.zenoh import TelemetryError
from uamflight_sim.campaign.logcheck import check_log

# `alone`: the world runs in real time, so a second xdist worker flying a SITL mission beside it starves
# it (seen: servo_lost / offboard loss at load average 5-6); make test runs it by itself after the rest.
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone]

WALL_LIMIT_S = 600.0  # a hang guard, far above the ~150 s the run takes on a loaded 2-core machine


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _connect(cfg: GroundStationConfig, deadline_s: float, on_message: object) -> GroundStation:
    end = time.monotonic() + deadline_s
    while True:
        try:
            return GroundStation("sim", cfg, on_message=on_message).open()  # type: ignore[arg-type]
        except TelemetryError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)


def _rate_hz(stamps: list[float]) -> float:
    return (len(stamps) - 1) / (stamps[-1] - stamps[0])


def test_wire_sitl_lands_on_the_20_6_deg_roof_with_telemetry_and_flight_log(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    run_dir = tmp_path / "run"
    cmd = [sys.executable, "-m", "uamflight.cli", "sim", "--wire", "--slope", "20.6", "--json"]
    cmd += ["--max-wall-s", str(WALL_LIMIT_S), "--telemetry", "--zenoh-listen", endpoint]
    cmd += ["--log", str(run_dir)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    received: dict[str, list[object]] = {}
    try:

        def record(topic: str, msg: object) -> None:
            received.setdefault(topic, []).append(msg)

        gs = _connect(GroundStationConfig(connect=(endpoint,)), 60, record)
        try:
            out, err = proc.communicate(timeout=WALL_LIMIT_S + 60)
        finally:
            gs.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    wall_s = time.perf_counter() - t0
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON summary (exit {proc.returncode}):\n{out[-2000:]}\n{err[-3000:]}"
    s = json.loads(lines[-1])
    w = s["wire"]
    print(
        f"wire SITL: {wall_s:.1f} s wall, sim {s['sim_time_s']:.1f} s, incline error {s['incline_error_deg']}"
        f" deg, {w['gyro_samples']} gyro / {w['motor_samples']} motor samples,"
        f" bridge slip {w['bridge_slip_s']} s, telemetry { ({k: len(v) for k, v in received.items()}) }"
    )
    assert s["landed"], {k: s[k] for k in ("outcome", "reason", "message", "phases", "rejected_contacts")}
    assert proc.returncode == 0
    # The in-process runs are bound at the README's 0.5 deg; the wire run is real time, so its sample
    # timing moves with the host's stalls (20-370 ms measured on CI) and it is not repeatable: measured
    # 0.42 deg once under load. 1.0 deg keeps it at twice the target without failing on one slow sample.
    assert abs(s["incline_error_deg"]) <= 1.0, s
    assert s["false_contacts"] == 0, s
    assert s["disarmed"] and s["final_tilt_deg"] < 5.0
    assert w["arm_force_commands"] == 0 and w["link_losses"] == 0
    # the observer ran on the wire's samples: ~250 Hz body rates, ~100 Hz motors over the whole flight
    assert w["gyro_samples"] > 0.9 * 250 * s["sim_time_s"]
    assert w["motor_samples"] > 0.9 * 100 * s["sim_time_s"]

    # Telemetry: the subscriber got the state and observer streams at their configured rates (vehicle
    # clock; the observer is DROP QoS, so some loss on a loaded machine), and every registered contact.
    states = [m for m in received.get("state", []) if isinstance(m, StateMsg)]
    observers = [m for m in received.get("observer", []) if isinstance(m, ObserverMsg)]
    assert len(states) > 100 and len(observers) > 100, {k: len(v) for k, v in received.items()}
    assert 0.9 * 20.0 <= _rate_hz([m.t_s for m in states]) <= 1.05 * 20.0
    assert 0.5 * 100.0 <= _rate_hz([m.t_s for m in observers]) <= 1.05 * 100.0
    # The final sample, after the mission ended, has the last phase (the state stream's rate limit may
    # drop its state message; the phase's log event is never rate-limited).
    assert "phase done" in [m.text for m in received.get("log", []) if isinstance(m, LogMsg)]
    contacts = [m for m in received.get("contact", []) if isinstance(m, ContactMsg) and m.arm is not None]
    assert [c.arm for c in contacts] == [c["arm"] for c in s["contacts"]]

    # The flight log: complete (header, footer, CRCs, no drops) up to the mission's end, which is on the
    # app's clock in the log (the summary's times are the autopilot's).
    log = run_dir / "flight.mcap"
    end_app_s = s["phases"][-1]["end_s"] + w["clock_offset_s"]
    check = check_log(log, {"sim_time_s": end_app_s})
    assert check.complete, check.problems
    contents = read_log(log)
    assert not contents.truncated
    flown_s = s["phases"][-1]["end_s"] - s["phases"][0]["start_s"]
    assert len(contents.topic("raw/gyro")) > 0.9 * 250 * flown_s  # every body-rate sample the mission used
    logged = [m.data["arm"] for m in contents.topic("contact") if m.data["arm"] is not None]
    assert logged == [c["arm"] for c in s["contacts"]]
    assert (run_dir / "summary.json").is_file() and (run_dir / "trace.json").is_file()
    # The 3-D scene has the world's true roof too (the served world tells it at start): its plane's
    # normal is the summary's true roof normal.
    (roof, *_) = contents.topic("/scene/roof_true")
    (cube,) = roof.data["entities"][0]["cubes"]
    assert roof.data["entities"][0]["frame_id"] == "world_ned" and cube["size"]["z"] < 0.05
    true_incline = s["true_incline_deg"]
    q = cube["pose"]["orientation"]  # the patch's z axis is the roof normal: its tilt is the incline
    tilt = math.degrees(math.acos(min(1.0, abs(1.0 - 2.0 * (q["x"] ** 2 + q["y"] ** 2)))))
    assert abs(tilt - true_incline) < 1e-6
