"""The wire world's record of the setpoint stream: its longest gap while armed (`LinkRecord`), which tells
an offboard-loss failsafe caused by the stream (the app, MAVSDK, the link) from one of the autopilot."""

from __future__ import annotations

import socket
from types import SimpleNamespace

from pymavlink.dialects.v20 import common as mav

from uamflight.config import load_vehicle
from uamflight_sim.px4.autopilot import Autopilot
from uamflight_sim.wire.mavlink.link import Px4Link


class _Sink:
    def write(self, buf: bytes) -> None:
        pass


def test_the_longest_setpoint_gap_while_armed_and_its_end_are_recorded() -> None:
    core = SimpleNamespace(ap=Autopilot(load_vehicle(), 1000), t_s=0.0, est_t_s=0.0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        link = Px4Link(core, sock, ("127.0.0.1", 9))  # type: ignore[arg-type]
        g = mav.MAVLink(_Sink(), srcSystem=245, srcComponent=190)

        def setpoint_at(t_s: float) -> None:
            core.t_s = t_s
            msg = g.set_position_target_local_ned_encode(
                0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b100111111000, 1, 2, -3, 0, 0, 0, 0, 0, 0, 0, 0
            )
            link.receive(msg.pack(g))

        for t in (0.0, 5.0):  # disarmed: a long pause before arming is no gap of the flight
            setpoint_at(t)
        assert link.rec.setpoint_gap_max_s == 0.0 and link.rec.setpoint_gap_max_end_s is None
        core.ap.arm(5.0)
        for t in (5.05, 5.10, 5.80, 5.85, 5.90):
            setpoint_at(t)
    assert link.rec.setpoints == 7
    assert abs(link.rec.setpoint_gap_max_s - 0.70) < 1e-9 and link.rec.setpoint_gap_max_end_s == 5.80
