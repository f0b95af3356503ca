"""Wire-level SITL end to end: `uamflight sim --wire` lands through real MAVSDK and the real serial driver.

The world runs in real time in its own process; this is the drone's code path (mavsdk + feetech backends,
RealClock). CI target: under 3 minutes of wall time on a loaded 2-core machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

WALL_LIMIT_S = 180.0


def test_wire_sitl_lands_on_the_20_6_deg_roof_in_under_3_minutes() -> None:
    t0 = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "uamflight.cli",
            "sim",
            "--wire",
            "--slope",
            "20.6",
            "--json",
            "--max-wall-s",
            str(WALL_LIMIT_S),
        ],
        capture_output=True,
        text=True,
        timeout=WALL_LIMIT_S + 60,
        check=False,
    )
    wall_s = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON summary (exit {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    s = json.loads(lines[-1])
    w = s["wire"]
    print(
        f"wire SITL: {wall_s:.1f} s wall, sim {s['sim_time_s']:.1f} s, incline error {s['incline_error_deg']}"
        f" deg, {w['gyro_samples']} gyro / {w['motor_samples']} motor samples,"
        f" bridge slip {w['bridge_slip_s']} s"
    )
    assert s["landed"], s
    assert proc.returncode == 0
    assert abs(s["incline_error_deg"]) <= 1.5, s
    assert s["false_contacts"] == 0, s
    assert s["disarmed"] and s["final_tilt_deg"] < 5.0
    assert w["arm_force_commands"] == 0 and w["link_losses"] == 0
    # the observer ran on the wire's samples: ~250 Hz body rates, ~100 Hz motors over the whole flight
    assert w["gyro_samples"] > 0.9 * 250 * s["sim_time_s"]
    assert w["motor_samples"] > 0.9 * 100 * s["sim_time_s"]
    assert wall_s < WALL_LIMIT_S
