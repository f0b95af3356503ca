"""Reads of the autopilot outside the Flight port: parameters and firmware (`uamflight preflight`).

MAVSDK's Param and Info plugins on the System a running MavsdkFlight found. PX4 types each parameter;
asking for the wrong type fails (`ParamResult.WRONG_TYPE`), so the caller says which are INT32.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterable
from typing import Any

from mavsdk.asyncio.plugins.info import InfoAsync, InfoError
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError

from uamflight.backends.mavsdk.executor import install_on_running_loop
from uamflight.backends.mavsdk.release import release

log = logging.getLogger(__name__)


async def read_params(
    system: Any, int_names: Iterable[str], float_names: Iterable[str], timeout_s: float
) -> dict[str, float | None]:
    """Each parameter's value, None where the autopilot does not answer or has no such parameter."""
    param = ParamAsync(system)
    out: dict[str, float | None] = {}
    try:
        for names, get in ((int_names, param.get_param_int), (float_names, param.get_param_float)):
            for name in names:
                try:
                    async with asyncio.timeout(timeout_s):
                        out[name] = float(await get(name))
                except (ParamError, TimeoutError) as exc:
                    log.info("parameter %s: %s", name, exc)
                    out[name] = None
    finally:
        release(param, install_on_running_loop())  # a timed-out get may still be inside the plugin
    return out


async def firmware_version(system: Any, timeout_s: float) -> str | None:
    """The flight software's semantic version ('1.14.3'), None when the autopilot does not say."""
    info = InfoAsync(system)
    try:
        async with asyncio.timeout(timeout_s):
            v = await info.get_version()
    except (InfoError, TimeoutError) as exc:
        log.info("autopilot version: %s", exc)
        return None
    finally:
        release(info, install_on_running_loop())
    return f"{v.flight_sw_major}.{v.flight_sw_minor}.{v.flight_sw_patch}"
