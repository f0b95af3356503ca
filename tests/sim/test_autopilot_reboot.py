"""The world's autopilot reboot (uamflight_sim/wire/mavlink/boot.py): silent and without outputs while it
boots, then a new boot as PX4 comes up: disarmed, landed, clocks and sequence numbers from zero, streams at
their default rates. On a real UDP socket, decoded by pymavlink."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from uamflight.config import load_vehicle
from uamflight_sim.px4.autopilot import Autopilot
from uamflight_sim.wire.mavlink.link import DEFAULT_INTERVAL_S, Px4Link

VEHICLE = load_vehicle()


@pytest.fixture
def wire() -> Iterator[tuple[Px4Link, socket.socket, Any]]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    core = SimpleNamespace(ap=Autopilot(VEHICLE, 1000), t_s=0.0, est_t_s=0.0)
    link = Px4Link(core, tx, rx.getsockname())  # type: ignore[arg-type]
    yield link, rx, core
    rx.close()
    tx.close()


def _read(rx: socket.socket) -> list[Any]:
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    out: list[Any] = []
    while True:
        try:
            data = rx.recv(65536)
        except TimeoutError:
            return out
        out += [m for m in parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        rx.settimeout(0.05)


def test_a_reboot_goes_silent_drops_the_outputs_and_comes_back_as_a_new_boot(wire: Any) -> None:
    link, rx, core = wire
    ap = link.ap
    ap.arm(0.0)
    ap.takeoff(0.0, 1.5)
    ap.u = [0.6] * ap.n_motors
    link.interval_s[mav.MAVLINK_MSG_ID_HIGHRES_IMU] = 0.004  # the app asked for 250 Hz
    core.t_s = core.est_t_s = 40.0
    link.on_gyro(40.0, (0.1, 0.0, 0.0))
    link.periodic()
    before = _read(rx)
    assert any(m.get_type() == "HIGHRES_IMU" and m.time_usec == 40_000_000 for m in before)
    seq_before = max(m.get_seq() for m in before)

    link.begin_reboot(3.0)
    assert not ap.armed and ap.u == [0.0] * ap.n_motors  # the ESCs see no signal
    core.t_s = 42.9
    link.on_gyro(42.9, (0.0, 0.0, 0.0))
    link.periodic()
    assert _read(rx) == []  # nothing while it boots

    core.t_s = core.est_t_s = 43.0
    link.periodic()
    link.on_gyro(43.02, (0.0, 0.0, 0.0))
    after = _read(rx)
    types = {m.get_type() for m in after}
    assert "HEARTBEAT" in types and "HIGHRES_IMU" in types
    assert min(m.get_seq() for m in after) == 0 < seq_before  # sequence numbers from zero
    imu = [m for m in after if m.get_type() == "HIGHRES_IMU"]
    assert imu[0].time_usec == 20_000  # 20 ms into the new boot, not 43 s
    hb = next(m for m in after if m.get_type() == "HEARTBEAT")
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and ap.landed
    assert link.interval_s == DEFAULT_INTERVAL_S  # our 250 Hz request went with the old boot
    assert link.boots.reboots == [(40.0, 43.0)] and link.boots.boot_s == 43.0


def test_a_reboot_time_out_of_range_is_refused(wire: Any) -> None:
    link, _, _ = wire
    for bad in (0.0, -1.0, 61.0):
        with pytest.raises(ValueError, match="reboot time"):
            link.begin_reboot(bad)
