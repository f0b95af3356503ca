"""The loop profile (uamflight.debug.loop_profile): every callback's CPU charged to its component."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from uamflight.debug.loop_profile import LOOP_ITSELF, OTHER, LoopProfile, component_of


def _burn(seconds: float) -> None:
    t0 = time.thread_time()
    while time.thread_time() - t0 < seconds:
        pass


class FeetechBus:  # a callback's qualname is what names its component
    def _on_readable(self) -> None:
        _burn(0.02)


async def _scenario() -> None:
    async def work(seconds: float) -> None:
        for _ in range(5):
            _burn(seconds / 5)
            await asyncio.sleep(0)

    loop = asyncio.get_running_loop()
    loop.call_soon(FeetechBus()._on_readable)
    async with asyncio.TaskGroup() as tg:
        tg.create_task(work(0.10), name="pipeline.gyro")
        tg.create_task(work(0.05), name="mission")
        tg.create_task(work(0.0), name="somebody.else")


def test_the_callbacks_cpu_goes_to_their_components(tmp_path: Path) -> None:
    original = asyncio.Handle._run
    profile = LoopProfile()
    profile.install()
    try:
        asyncio.run(_scenario())
    finally:
        profile.uninstall()
    assert asyncio.Handle._run is original  # put back
    profile.write(tmp_path / "p.json")
    r = profile.report()
    comps = r["components"]
    assert comps["pipeline"]["cpu_s"] == pytest.approx(0.10, abs=0.02)
    assert comps["mission"]["cpu_s"] == pytest.approx(0.05, abs=0.02)
    assert comps["servo bus"]["cpu_s"] == pytest.approx(0.02, abs=0.01)
    assert comps["pipeline"]["calls"] >= 5 and OTHER in comps
    assert r["callbacks"]["pipeline.gyro"]["component"] == "pipeline"
    # what no callback took is the loop's own, and the shares cover the loop thread's CPU
    assert comps[LOOP_ITSELF]["cpu_s"] >= 0.0
    assert sum(c["share"] for c in comps.values()) == pytest.approx(1.0, abs=1e-6)
    assert (tmp_path / "p.json").read_text().startswith("{")


def test_names_map_to_components() -> None:
    assert component_of("arms.bus") == "servo bus"
    assert component_of("SampleSplitter._from_autopilot") == "autopilot link"
    assert component_of("mavsdk.setpoints") == "autopilot link"
    assert component_of("guidance.stream") == "mission"
    assert component_of("telemetry.tap") == "telemetry and log"
    assert component_of("_set_result_unless_cancelled") == OTHER
