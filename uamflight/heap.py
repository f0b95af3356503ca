"""Keep the cyclic garbage collector's full collections short in a long-running real-time process.

A generation-2 collection walks every tracked object: after start-up (numpy, pydantic, MAVSDK, PyBullet
and their modules) that took 13-15 ms in `uamflight run` and 29 ms in the wire world, measured with
`gc.callbacks` on this host; in the world it was the 34-36 ms gyro stall `uamflight bench app` saw.
`gc.freeze()` moves what start-up made into a permanent generation that collections skip, so later
ones walk only what the flight allocates. Only for processes that fly one mission (the drone's `run`,
`sitl serve`): a campaign worker that flies many would keep its earlier missions' cycles forever.
"""

from __future__ import annotations

import gc


def settle_heap() -> int:
    """Collect once, then freeze what survived; the number of objects frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
