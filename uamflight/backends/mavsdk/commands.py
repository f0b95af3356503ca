"""Commands to the autopilot: the retry policy, set once here, and COMMAND_LONG through MavlinkDirect.

A command is sent again, up to `command_retries` times, while the autopilot does not answer (a lossy
link loses the command or its ACK: 30 % loss each way lost the offboard switch in the companion fault
campaign, MAVSDK's own retransmissions included) or answers TEMPORARILY_REJECTED (MAVLink's "try again
later"; after an outage the command can arrive before the first fresh setpoint, and PX4 then rejects
offboard). Any other refusal is final: a DENIED arm is not retried into an accepted one.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Awaitable, Callable
from typing import TypeVar

from mavsdk.asyncio.plugins.action import ActionError
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkDirectError, MavlinkMessage
from mavsdk.asyncio.plugins.telemetry import TelemetryError

from uamflight.backends.mavsdk.telemetry import Stats
from uamflight.errors import FlightError
from uamflight.ports import Clock

log = logging.getLogger("uamflight.backends.mavsdk.flight")  # the flight's journal name, as before
T = TypeVar("T")
MAV_RESULTS = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}
# Before a command the autopilot turned down "for now" goes again: PX4 rejects offboard until a setpoint is
# younger than COM_OF_LOSS_T, and the 20 Hz stream has sent ten by then.
COMMAND_RETRY_PAUSE_S = 0.5


class _TryAgain(FlightError):
    """MAV_RESULT_TEMPORARILY_REJECTED: the command is valid, the autopilot cannot take it just now."""


async def with_retries(
    what: str, make: Callable[[], Awaitable[T]], timeout_s: float, retries: int, clock: Clock, stats: Stats
) -> T:
    """`make()` sent and awaited within `timeout_s`, again on no answer or "try again later" (module doc);
    `FlightError` when it is refused, or unanswered `retries + 1` times."""
    for attempt in range(retries + 1):
        last = attempt == retries
        try:
            async with asyncio.timeout(timeout_s):
                return await make()
        except _TryAgain as exc:
            if last:
                raise FlightError(str(exc)) from exc
            await clock.sleep(COMMAND_RETRY_PAUSE_S)
        except TimeoutError as exc:
            if last:
                raise FlightError(f"{what}: no answer from the autopilot in {timeout_s:g} s") from exc
        except (ActionError, TelemetryError, MavlinkDirectError) as exc:
            name = getattr(exc.result, "name", exc.result)
            if last or name != "TIMEOUT":
                raise FlightError(f"{what} refused: {name}") from exc
        stats.command_retries += 1
        log.warning("%s: no answer from the autopilot, sending it again", what)
    raise AssertionError("unreachable")  # the last attempt returns or raises


async def command_long(direct: MavlinkDirectAsync, what: str, command: int, *params: float) -> None:
    """COMMAND_LONG to system 1, component 1, and its ACK; `FlightError` unless ACCEPTED."""
    p = [*params, *[0.0] * (7 - len(params))]
    fields = {
        "target_system": 1,
        "target_component": 1,
        "command": command,
        "confirmation": 0,
        **{f"param{i + 1}": float(v) for i, v in enumerate(p)},
    }
    ack = await direct.send_command(MavlinkMessage("COMMAND_LONG", 0, 0, 1, 1, json.dumps(fields)))
    result = int(json.loads(ack.fields_json).get("result", -1)) if ack.fields_json else -1
    if result != 0:
        error = _TryAgain if result == 1 else FlightError
        raise error(f"{what} refused: {MAV_RESULTS.get(result, f'no ACK ({result})')} (command {command})")
