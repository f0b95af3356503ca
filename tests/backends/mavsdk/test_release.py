"""A MAVSDK instance is freed only once no executor call is inside it (release.py)."""

from __future__ import annotations

import sys
import threading
import time

import pytest

import uamflight.backends.mavsdk.release as rel
from uamflight.backends.mavsdk.executor import DaemonExecutor


class FakeInstance:
    def __init__(self) -> None:
        self.destroyed = threading.Event()

    def destroy(self) -> None:
        self.destroyed.set()


def test_with_no_call_in_flight_the_instance_is_freed_at_once() -> None:
    ex = DaemonExecutor()
    assert ex.submit(lambda: 1).result(timeout=2.0) == 1
    inst = FakeInstance()
    assert rel.release(inst, ex) is True and inst.destroyed.is_set()
    assert rel.release(FakeInstance(), None) is True  # no executor: nothing can be inside
    ex.shutdown()


def test_a_call_in_flight_defers_the_free_until_it_ends() -> None:
    ex = DaemonExecutor()
    gate = threading.Event()
    stuck = ex.submit(gate.wait, 10.0)
    inst = FakeInstance()
    assert rel.release(inst, ex) is False
    assert not inst.destroyed.wait(0.2), "freed under a running call"
    assert rel.pending() == 1
    gate.set()
    assert stuck.result(timeout=2.0) is True
    assert inst.destroyed.wait(2.0)
    deadline = time.monotonic() + 2.0
    while rel.pending() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rel.pending() == 0
    ex.shutdown()


def test_in_flight_counts_queued_calls_and_cancelled_ones_down() -> None:
    ex = DaemonExecutor()
    gate = threading.Event()
    futs = [ex.submit(gate.wait, 10.0) for _ in range(3)]
    assert ex.in_flight == 3
    assert not ex.wait_settled(0.05)
    gate.set()
    for f in futs:
        f.result(timeout=2.0)
    assert ex.wait_settled(2.0) and ex.in_flight == 0
    ex.shutdown()


def test_at_exit_an_instance_still_in_use_is_pinned_not_freed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rel, "EXIT_WAIT_S", 0.1)
    monkeypatch.setattr(rel, "RELEASE_WAIT_S", 0.05)  # the releaser gives up first
    ex = DaemonExecutor()
    gate = threading.Event()
    ex.submit(gate.wait, 10.0)
    inst = FakeInstance()
    assert rel.release(inst, ex) is False
    time.sleep(0.2)  # the releaser has given up: the instance waits for the exit hook
    rel._settle_at_exit()
    assert not inst.destroyed.is_set() and rel.pending() == 0
    held_by_a_local_only = FakeInstance()
    assert sys.getrefcount(inst) == sys.getrefcount(held_by_a_local_only) + 1  # pinned: never dropped
    gate.set()
    ex.shutdown()


class SlowPlugin:
    """Like mavsdk's plugins: the handle taken under a lock, the C destroy (GIL released) outside it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._handle: int | None = 1
        self.inside = False

    def destroy(self) -> None:
        with self._lock:
            handle, self._handle = self._handle, None
        if handle:
            self.inside = True
            time.sleep(0.2)
            self.inside = False


class OwnerInstance(FakeInstance):
    """A Mavsdk whose destroy() frees its System's plugins (a no-op for one already taken), then itself."""

    def __init__(self, plugin: SlowPlugin) -> None:
        super().__init__()
        self.plugin = plugin
        self.plugin_half_freed: bool | None = None

    def destroy(self) -> None:
        self.plugin.destroy()
        time.sleep(0.05)
        self.plugin_half_freed = self.plugin.inside  # libcmavsdk aborts here when True
        super().destroy()


def test_a_deferred_plugin_and_its_instance_are_never_destroyed_side_by_side() -> None:
    """CI once aborted in libcmavsdk ("System(s) still referenced by a plugin"): read_params' Param and the
    flight's instance were both deferred behind one timed-out call, and both releasers woke when it ended."""
    ex = DaemonExecutor()
    gate = threading.Event()
    ex.submit(gate.wait, 10.0)
    plugin = SlowPlugin()
    inst = OwnerInstance(plugin)
    assert rel.release(plugin, ex) is False and rel.release(inst, ex) is False
    gate.set()
    assert inst.destroyed.wait(3.0)
    assert inst.plugin_half_freed is False
    ex.shutdown()
