"""The link's two plain parts: its way out (datagrams to the companion, with the campaign's loss) and
its record of what came in (for tests and the world's status). Px4Link (link.py) speaks MAVLink over them.
"""

from __future__ import annotations

import math
import random
import socket
from collections import deque
from dataclasses import dataclass, field


class UdpOut:
    """pymavlink's `file`: datagrams to the companion's port (like PX4 SITL's onboard instance)."""

    def __init__(self, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.sock, self.addr, self.up = sock, addr, True
        self.sent = 0
        # A flaky radio (the companion fault campaign): each datagram lost with this probability, each
        # way; its own seeded generator, so the world's noise draws do not change with it.
        self.loss_rate = 0.0
        self.lost = 0
        self._rng = random.Random(0x11A5)

    def reseed(self, seed: int) -> None:
        self._rng.seed(seed)

    def drop(self) -> bool:
        if self.loss_rate > 0.0 and self._rng.random() < self.loss_rate:
            self.lost += 1
            return True
        return False

    def write(self, buf: bytes) -> None:
        if not self.up or self.drop():
            return  # link cut or datagram lost: gone on the wire
        try:
            self.sock.sendto(buf, self.addr)
            self.sent += 1
        except OSError:
            pass  # nobody listening yet (ECONNREFUSED on loopback): like a radio, keep going


@dataclass
class LinkRecord:
    """What arrived over the link, for tests (every COMMAND_LONG, setpoint counts and times)."""

    commands: deque[tuple[float, int, tuple[float, ...]]] = field(default_factory=lambda: deque(maxlen=5000))
    setpoints: int = 0
    last_setpoint_s: float = -math.inf
    # The longest wait between two setpoints while armed [s] and when it ended (sim time): a failsafe
    # for an old setpoint then says whether the stream stopped arriving or the autopilot lagged.
    setpoint_gap_max_s: float = 0.0
    setpoint_gap_max_end_s: float | None = None
    received: int = 0
    bad_data: int = 0  # garbage, bad CRC, truncated frames: dropped
    intervals_us: dict[int, float] = field(default_factory=dict)
    sent_count: dict[int, int] = field(default_factory=dict)
    # Every offboard request: (time, MAV_RESULT, age of the last setpoint [s]) - why one was turned down.
    offboard_requests: deque[tuple[float, int, float]] = field(default_factory=lambda: deque(maxlen=500))
