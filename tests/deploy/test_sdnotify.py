"""The sd_notify client: datagrams on a path or abstract socket, no-op when unset, health-based watchdog."""

from __future__ import annotations

import asyncio
import math
import os
import socket
from pathlib import Path

import pytest

from uamflight.sdnotify import SdNotify, watchdog_loop


def _receiver(addr: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(addr)
    s.settimeout(1.0)
    return s


def test_path_socket_gets_each_message(tmp_path: Path) -> None:
    addr = str(tmp_path / "n.sock")
    rx = _receiver(addr)
    n = SdNotify({"NOTIFY_SOCKET": addr})
    assert n.enabled
    assert n.ready("takeoff\nat t 0")
    assert rx.recv(4096) == b"READY=1\nSTATUS=takeoff at t 0"  # a newline cannot start a new field
    assert n.watchdog() and rx.recv(4096) == b"WATCHDOG=1"
    assert n.stopping("bye") and rx.recv(4096) == b"STOPPING=1\nSTATUS=bye"
    n.close()
    rx.close()


def test_abstract_namespace() -> None:
    name = f"uamflight-test-{os.getpid()}"
    rx = _receiver("\0" + name)
    n = SdNotify({"NOTIFY_SOCKET": "@" + name})
    assert n.status("probe")
    assert rx.recv(4096) == b"STATUS=probe"
    rx.close()


def test_unset_is_a_no_op_and_a_dead_socket_never_raises(tmp_path: Path) -> None:
    off = SdNotify({})
    assert not off.enabled and not off.ready() and off.watchdog_s is None
    dead = SdNotify({"NOTIFY_SOCKET": str(tmp_path / "nobody.sock")})
    assert dead.enabled and not dead.watchdog()


def test_watchdog_period_only_for_this_pid() -> None:
    pid = str(os.getpid())
    assert SdNotify({"WATCHDOG_USEC": "4000000", "WATCHDOG_PID": pid}).watchdog_s == 4.0
    assert SdNotify({"WATCHDOG_USEC": "4000000", "WATCHDOG_PID": "1"}).watchdog_s is None
    assert SdNotify({"WATCHDOG_USEC": "junk"}).watchdog_s is None


@pytest.mark.asyncio
async def test_watchdog_pings_only_while_the_heartbeat_advances(tmp_path: Path) -> None:
    addr = str(tmp_path / "w.sock")
    rx = _receiver(addr)
    rx.setblocking(False)
    n = SdNotify({"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": "40000"})  # ping every 20 ms
    beat = [-math.inf]
    task = asyncio.create_task(watchdog_loop(n, lambda: beat[0]))

    def drain() -> int:
        k = 0
        while True:
            try:
                assert rx.recv(64) == b"WATCHDOG=1"
            except BlockingIOError:
                return k
            k += 1

    await asyncio.sleep(0.1)  # before the first heartbeat (start-up): pings
    assert drain() >= 2
    for i in range(10):  # beating: pings
        beat[0] = float(i)
        await asyncio.sleep(0.02)
    assert drain() >= 4
    await asyncio.sleep(0.05)  # the last beat may still earn one ping
    drain()
    await asyncio.sleep(0.2)  # stuck: the heartbeat does not move
    assert drain() == 0
    task.cancel()
    rx.close()
