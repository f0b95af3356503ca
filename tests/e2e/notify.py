"""What systemd would read from a fake `$NOTIFY_SOCKET` (the `notify_socket` fixture: conftest.py)."""

from __future__ import annotations

import socket
import subprocess
import time
from collections.abc import Callable

Message = tuple[float, str]  # arrival time since the start [s], the datagram


def collect(
    proc: subprocess.Popen[str],
    sock: socket.socket,
    timeout_s: float,
    on_message: Callable[[float, str, subprocess.Popen[str]], None] | None = None,
) -> tuple[subprocess.CompletedProcess[str], list[Message]]:
    """Every notification of `proc` with its arrival time until it exits; the process's outcome."""
    messages: list[Message] = []
    t0 = time.monotonic()
    try:
        while proc.poll() is None or _pending(sock):
            if time.monotonic() - t0 > timeout_s:
                raise AssertionError(f"{proc.args} did not end in {timeout_s} s")
            try:
                data = sock.recv(4096).decode()
            except TimeoutError:
                continue
            t = time.monotonic() - t0
            messages.append((t, data))
            if on_message is not None:
                on_message(t, data, proc)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), messages


def _pending(sock: socket.socket) -> bool:
    try:
        sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT)
    except (BlockingIOError, TimeoutError):  # a socket with a timeout reports EAGAIN as a timeout
        return False
    return True


def statuses(messages: list[Message]) -> list[tuple[float, str]]:
    out = []
    for t, m in messages:
        for line in m.splitlines():
            if line.startswith("STATUS="):
                out.append((t, line.removeprefix("STATUS=")))
    return out


def watchdogs(messages: list[Message]) -> list[float]:
    return [t for t, m in messages if "WATCHDOG=1" in m.splitlines()]
