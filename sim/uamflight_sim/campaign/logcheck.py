"""Is a run's flight log (runs/<id>/flight.mcap, `uamflight.telemetry.log.FlightLog`) complete?

Checked, in this order (the first failure is reported, with what was read up to it):

1. the file is there and not empty;
2. it reads record by record to its end with the CRCs of every chunk and of the data section checked
   (mcap's StreamReader): a header with the `uamflight` profile first, a footer last, nothing cut or
   corrupt in between;
3. it holds `state` messages, and the last one is at or after the summary's end (`sim_time_s`, within
   `END_TOLERANCE_S`; a wire run's: the mission's end on the app's clock, `wire.mission_end_app_s`): the
   log covers the run to its end, the final state included;
4. the last `health` message reports no dropped log messages (`log_drops` 0).

Not checked: that every message the mission produced is in the file (drops after the last health
message, 0.5 s before the end at most, would go unseen), or that the messages match their JSON schemas.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Footer, Header, Message
from mcap.stream_reader import StreamReader

from uamflight.telemetry.log import PROFILE

LOG_FILE = "flight.mcap"
# The final state sample is taken after the mission ends (uamflight_sim.inprocess.run); one tap period of
# slack
# (uamflight.telemetry_feed.TAP_PERIOD_S) for a run whose world stopped between two samples.
END_TOLERANCE_S = 0.011


@dataclass
class LogCheck:
    complete: bool
    problems: list[str] = field(default_factory=list)
    messages: int = 0
    last_state_t_s: float | None = None


def check_log(path: Path, summary: dict[str, Any]) -> LogCheck:
    """See the module docstring; `summary` gives the end time (a crash summary has none: check 3 fails)."""
    if not path.is_file():
        return LogCheck(False, [f"{path.name}: missing"])
    if path.stat().st_size == 0:
        return LogCheck(False, [f"{path.name}: empty"])
    topics: dict[int, str] = {}
    last: dict[str, Message] = {}
    n = 0
    first: object = None
    final: object = None
    try:
        with path.open("rb") as f:
            for rec in StreamReader(f, validate_crcs=True).records:
                if first is None:
                    first = rec
                final = rec
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    n += 1
                    last[topics.get(rec.channel_id, "?")] = rec
    except Exception as exc:  # any reader error: cut, corrupt or not an MCAP file
        return LogCheck(
            False, [f"{path.name}: unreadable after {n} messages: {type(exc).__name__}: {exc}"], n
        )
    out = LogCheck(True, [], n)
    if not isinstance(first, Header) or first.profile != PROFILE:
        out.problems.append(f"{path.name}: no '{PROFILE}' header")
    if not isinstance(final, Footer):
        out.problems.append(f"{path.name}: no footer (cut short after {n} messages)")
    state = last.get("state")
    end = summary.get("sim_time_s")
    wire = summary.get("wire") or {}
    if wire and isinstance(end, int | float):
        # A wire run's log is stamped on the app's clock, and its world runs on after the mission until
        # it is stopped: the log must reach the mission's end (on the app's clock), sampled after it.
        end = wire.get("mission_end_app_s")
    if state is None:
        out.problems.append(f"{path.name}: no state messages")
    else:
        out.last_state_t_s = state.log_time * 1e-9
        if not isinstance(end, int | float):
            out.problems.append(f"{path.name}: the summary has no end time to compare with (a crash)")
        elif out.last_state_t_s < end - END_TOLERANCE_S:
            out.problems.append(
                f"{path.name}: last state at {out.last_state_t_s:.3f} s, before the run's end at {end:.3f} s"
            )
    health = last.get("health")
    if health is not None:
        drops = json.loads(health.data).get("log_drops", 0)
        if drops:
            out.problems.append(f"{path.name}: {drops} messages dropped by the log writer")
    out.complete = not out.problems
    return out
