"""Fixtures: virtual servos on a real pseudo-terminal, and a bus opened on it."""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterator

import pytest

from uamflight.backends.feetech.bus import FeetechBus
from uamflight.backends.feetech.emulator import FeetechEmulator

SEED_IDS = (11, 32, 13, 1, 2, 3)
# models as in config/vehicle.yaml (STS3215 pivot, STS3250 q2, STS3235 elbow)
SEED_MODELS = {11: 777, 1: 777, 32: 2825, 2: 2825, 13: 2057, 3: 2057}


@pytest.fixture
def emulator() -> Iterator[FeetechEmulator]:
    with FeetechEmulator(SEED_IDS, SEED_MODELS) as emu:
        yield emu


@pytest.fixture
async def bus(emulator: FeetechEmulator) -> AsyncIterator[FeetechBus]:
    # a generous margin: these tests are about data, not deadlines (those tests build their own bus)
    # 0.5 s: a loaded CI machine stalls a process for 20-370 ms (measured), longer than 20 ms.
    async with FeetechBus(emulator.path, retries=2, margin_s=0.5) as b:
        yield b
