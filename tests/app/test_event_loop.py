"""`event_loop` in the app config: asyncio's loop or uvloop's, and a RealClock that keeps its resolution on
both (uvloop's own loop time is in whole milliseconds)."""

from __future__ import annotations

import asyncio
import sys
import time
from pathlib import Path

import pytest

from uamflight.app import loop_factory
from uamflight.clock import RealClock
from uamflight.config import AppConfig
from uamflight.errors import ConfigError


def test_asyncio_is_the_default_and_means_asyncios_own_loop() -> None:
    assert AppConfig().event_loop == "asyncio"
    assert loop_factory("asyncio") is None


def _stamps() -> tuple[float, float, float]:
    async def main() -> tuple[float, float, float]:
        clock = RealClock()
        t0 = clock.now()
        end = time.monotonic() + 2e-4
        while time.monotonic() < end:  # a busy 0.2 ms inside one loop iteration
            pass
        t1 = clock.now()
        t_wake = clock.now() + 0.005
        await clock.sleep_until(t_wake)
        return t0, t1, clock.now() - t_wake

    factory = loop_factory("uvloop")
    assert factory is not None
    with asyncio.Runner(loop_factory=factory) as runner:
        assert type(runner.get_loop()).__module__.startswith("uvloop")
        return runner.run(main())


def test_on_uvloop_the_clock_keeps_sub_millisecond_stamps_and_wakes_on_time() -> None:
    t0, t1, late_s = _stamps()
    # It moved within one loop iteration: uvloop's own loop time is read once per iteration (and whole ms).
    assert t1 - t0 > 1.5e-4
    # uvloop rounds a delay to whole ms: up to one early; late by this host's scheduling, never by seconds
    assert -1.5e-3 < late_s < 0.5


def test_uvloop_not_installed_is_a_config_error_not_a_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "uvloop", None)  # `import uvloop` raises ImportError
    with pytest.raises(ConfigError, match="uvloop is not installed"):
        loop_factory("uvloop", Path("app.yaml"))
