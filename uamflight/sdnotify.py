"""systemd's notify protocol (sd_notify(3)) without libsystemd: READY, WATCHDOG, STATUS, STOPPING.

Each notification is one datagram of `KEY=value` lines to the unix socket named by `$NOTIFY_SOCKET`
(a path, or `@name` for the abstract namespace). Without `$NOTIFY_SOCKET` (a desk, a test, a campaign
worker) every call is a no-op, so the same code runs everywhere. Sending never blocks and never raises:
a lost notification must not touch the flight; systemd then acts on its own timeouts.

The watchdog here pings on the control loop's own health, not on a timer: `watchdog_loop` sends
WATCHDOG=1 only when the mission's heartbeat advanced since the previous ping, so a mission that is
stuck (a blocked await, a busy loop) stops the pings and systemd restarts the service.
"""

from __future__ import annotations

import logging
import math
import os
import socket
from collections.abc import Callable, Mapping

from uamflight.clock import RealClock

logger = logging.getLogger(__name__)
MAX_STATUS_CHARS = 200


class SdNotify:
    """A `$NOTIFY_SOCKET` client; `enabled` is False (and every call a no-op) when it is unset."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        addr = env.get("NOTIFY_SOCKET", "")
        self._addr: str | None = None
        if addr.startswith("@"):
            self._addr = "\0" + addr[1:]  # Linux abstract namespace: a leading NUL byte, no file
        elif addr.startswith("/"):
            self._addr = addr
        elif addr:
            logger.warning("NOTIFY_SOCKET=%r is not a unix socket path: notifications are off", addr)
        self._sock: socket.socket | None = None
        self._warned = False
        self.sent = 0
        self.watchdog_s = _watchdog_period(env)

    @property
    def enabled(self) -> bool:
        return self._addr is not None

    def send(self, *fields: str) -> bool:
        """Send `KEY=value` fields in one datagram; False when off or when the send failed."""
        if self._addr is None:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                self._sock.setblocking(False)  # a full receive queue drops the message, never stalls us
            self._sock.sendto("\n".join(fields).encode(), self._addr)
        except OSError as exc:
            if not self._warned:  # once: a missing socket would otherwise log at the watchdog rate
                self._warned = True
                logger.warning("sd_notify to %r failed: %s", self._addr.replace("\0", "@"), exc)
            return False
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        return self.send("READY=1", *_status(status))

    def watchdog(self) -> bool:
        return self.send("WATCHDOG=1")

    def status(self, text: str) -> bool:
        return self.send(*_status(text))

    def stopping(self, status: str | None = None) -> bool:
        return self.send("STOPPING=1", *_status(status))

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


def _status(text: str | None) -> tuple[str, ...]:
    if text is None:
        return ()
    one_line = " ".join(text.split())[:MAX_STATUS_CHARS]  # a newline would start a new KEY=value
    return (f"STATUS={one_line}",)


def _watchdog_period(env: Mapping[str, str]) -> float | None:
    """`$WATCHDOG_USEC` in seconds when it is meant for this process (`$WATCHDOG_PID`), else None."""
    usec = env.get("WATCHDOG_USEC", "")
    pid = env.get("WATCHDOG_PID", "")
    try:
        period_s = int(usec) / 1e6
        if pid and int(pid) != os.getpid():
            return None
    except ValueError:
        return None
    return period_s if period_s > 0.0 else None


async def watchdog_loop(notify: SdNotify, heartbeat_s: Callable[[], float]) -> None:
    """Ping WATCHDOG=1 at half the watchdog period while `heartbeat_s()` keeps advancing.

    The period is wall time (systemd's watchdog is), the health criterion is the heartbeat's own clock
    (sim time in SITL), so this works faster than real time too. Before the first heartbeat (start-up:
    connecting, opening the bus) it pings unconditionally; TimeoutStartSec and the preflight timeout
    bound that stage. Returns at once when no watchdog is configured.
    """
    if notify.watchdog_s is None or not notify.enabled:
        return
    wall = RealClock()
    period_s = notify.watchdog_s / 2.0
    last = heartbeat_s()
    while True:
        await wall.sleep(period_s)
        beat = heartbeat_s()
        if beat > last or beat == -math.inf:
            notify.watchdog()
        last = beat
