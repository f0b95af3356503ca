"""The ground's live Foxglove view (`uamflight monitor --foxglove`): Zenoh telemetry in, Foxglove out.

A real publisher and ground station on loopback Zenoh, the real foxglove-sdk server, a WebSocket client."""

from __future__ import annotations

import asyncio
import json
import threading

import pytest

from uamflight.config import ARM_SIDES, VehicleConfig
from uamflight.telemetry.foxglove_live import FoxgloveLive
from uamflight.telemetry.ground import GroundStation
from uamflight.telemetry.scene import WORLD
from uamflight.telemetry.zenoh import TelemetryPublisher

from .conftest import Loopback
from .foxglove_client import first_messages
from .test_zenoh import _stream


def test_the_ground_bridges_the_vehicles_telemetry_into_foxglove(
    loopback: Loopback, vehicle: VehicleConfig
) -> None:
    publisher = TelemetryPublisher("v9", loopback.vehicle)
    publisher.start()
    live = FoxgloveLive(vehicle, port=0).start()
    gs = GroundStation("v9", loopback.ground(), on_message=live.write).open()
    done = threading.Event()

    def fly() -> None:  # the vehicle's streams at their rates, in real time, until the client has its fill
        k = 0
        while not done.wait(0.01) and k < 3000:
            k += 1
            for topic in ("state", "arms", "observer"):
                publisher.publish(topic, _stream(topic, 100.0 + k * 0.01))

    flyer = threading.Thread(target=fly, daemon=True)
    flyer.start()
    try:
        _info, channels, got = asyncio.run(first_messages(live.port, {"/tf", "state", "observer"}, 30.0))
    finally:
        done.set()
        flyer.join(5.0)
        gs.close()
        live.stop()
        publisher.stop()
    assert channels["state"]["schemaName"] == "StateMsg"
    state = json.loads(got["state"][1])
    assert got["state"][0] == round(state["t_s"] * 1e9) and state["t_s"] > 100.0  # the vehicle's time
    tfs = json.loads(got["/tf"][1])["transforms"]
    by_child = {tf["child_frame_id"]: tf for tf in tfs}
    body = by_child["body"]["translation"]
    assert (body["x"], body["y"], body["z"]) == (1.0, 0.0, -1.5)  # the state's position, NED
    for side in ARM_SIDES:
        frame = f"arm_{side}/ee"
        while frame != WORLD:
            frame = by_child[frame]["parent_frame_id"]
    assert live.errors == 0 and live.dropped == 0


def test_without_the_sdk_the_view_says_how_to_get_it(
    vehicle: VehicleConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    from uamflight.telemetry.foxglove_live import FoxgloveUnavailable

    monkeypatch.setitem(sys.modules, "foxglove", None)  # as if foxglove-sdk were not installed
    with pytest.raises(FoxgloveUnavailable, match=r"pip install 'uamflight\[foxglove\]'"):
        FoxgloveLive(vehicle, port=0).start()


def test_a_taken_port_is_a_clear_error(vehicle: VehicleConfig) -> None:
    import socket

    from uamflight.telemetry.foxglove_live import FoxgloveUnavailable

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(FoxgloveUnavailable, match=f"cannot serve Foxglove on 127.0.0.1:{port}"):
            FoxgloveLive(vehicle, port=port).start()
