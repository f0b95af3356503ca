"""Telemetry of a real SITL run over two Zenoh sessions on loopback: topics, rates, authorized abort."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uamflight.telemetry.ground import GroundStation, GroundStationConfig
from uamflight.telemetry.messages import ObserverMsg, StateMsg
from uamflight.telemetry.zenoh import TelemetryError

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

GS_ID, GS_TOKEN = "gs1", "0123456789abcdef-good-token"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _connect(cfg: GroundStationConfig, deadline_s: float, on_message=None) -> GroundStation:  # type: ignore[no-untyped-def]
    end = time.monotonic() + deadline_s
    while True:
        try:
            return GroundStation("sim", cfg, on_message=on_message).open()
        except TelemetryError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)


def test_topics_rates_and_authorized_abort(tmp_path: Path) -> None:
    stations = tmp_path / "ground_stations.txt"
    stations.write_text(f"{GS_ID}:{GS_TOKEN}\n")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    # Paced at twice the drone's real time: the rates below are a flight's, with the publisher carrying
    # twice a flight's load. Unpaced (~25x) the streams leave in bursts of thousands a wall second, and
    # Zenoh's DROP policy sheds the observer samples a real flight never sends that fast (CI: 62 Hz).
    cmd = [sys.executable, "-m", "uamflight.cli", "sim", "--slope", "20.6", "--seed", "3", "--json"]
    cmd += ["--speed", "2"]
    cmd += ["--telemetry", "--zenoh-listen", endpoint, "--ground-stations", str(stations)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stamps: dict[str, list[float]] = {}

        def record(topic: str, msg: object) -> None:
            stamps.setdefault(topic, []).append(msg.t_s)  # type: ignore[attr-defined]

        good = GroundStationConfig(connect=(endpoint,), ground_station_id=GS_ID, token=GS_TOKEN)
        gs = _connect(good, 60, record)
        intruder = _connect(
            GroundStationConfig(connect=(endpoint,), ground_station_id=GS_ID, token="x" * 24), 10
        )
        try:
            # Wait for the first registered contact: every topic has flowed by then.
            assert gs.wait_for(lambda s: any(c.arm is not None for c in s.contacts), 120), (
                gs.store.snapshot().counts
            )
            snap = gs.store.snapshot()
            for topic in ("state", "observer", "arms", "contact", "health", "log"):
                assert snap.counts[topic] > 0, (topic, snap.counts)
            assert isinstance(snap.latest["observer"], ObserverMsg)
            assert isinstance(snap.latest["state"], StateMsg)
            # Rates on the vehicle's clock (sim time): the configured 100 Hz observer, 20 Hz state and arms.
            # The observer stream is DROP QoS by design (the freshest torque matters, not every sample),
            # so under a loaded CI machine some loss is allowed there; never more than the rate.
            for topic, hz, least in (("observer", 100.0, 0.8), ("state", 20.0, 0.9), ("arms", 20.0, 0.9)):
                ts = stamps[topic]
                rate = (len(ts) - 1) / (ts[-1] - ts[0])
                assert least * hz <= rate <= 1.05 * hz, (topic, rate)
            refused = intruder.command("abort", timeout_s=5.0)
            assert refused.refused and not refused.ok
            reply = gs.command("abort", timeout_s=5.0)
            assert reply.ok and not reply.refused
        finally:
            intruder.close()
            gs.close()
        out, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err[-2000:]
    s = json.loads(out)
    assert s["outcome"] == "aborted" and s["reason"] == "operator_abort", s
    assert s["disarmed"]
    home = s["final_pos_ned_m"]
    assert abs(home[0]) < 0.3 and abs(home[1]) < 0.3 and home[2] > -0.3  # flew home and landed
