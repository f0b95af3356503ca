"""Fixtures of the end-to-end tier."""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.e2e.wire_world import World, start_world


@pytest.fixture
def notify_socket(tmp_path: Path) -> Iterator[tuple[str, socket.socket]]:
    path = tmp_path / "notify.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(0.05)
    yield str(path), sock
    sock.close()


@pytest.fixture
def worlds(tmp_path: Path) -> Iterator[Callable[..., World]]:
    """Starts worlds (`worlds(*serve_args)`); kills what is still running at the end."""
    started: list[World] = []

    def start(*extra: str) -> World:
        started.append(start_world(tmp_path, *extra))
        return started[-1]

    yield start
    for w in started:
        if w.proc.poll() is None:
            w.proc.kill()
            w.proc.communicate()


@pytest.fixture
def world(worlds: Callable[..., World]) -> World:
    return worlds()
