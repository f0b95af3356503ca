"""How fast and how hard the arms felt the roof (issue #18): per run and per detection channel.

From each run's contacts in results.jsonl (the sim summary's ground truth): the latency from the first
true touch to the detection, the roof's true force on the arm at detection, and the flight's time from
take-off to disarmed. A markdown table per run and the distribution per channel (torque, load, blocked).
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable
from typing import Any

CHANNELS = ("load", "torque", "blocked")


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def _true_contacts(r: dict[str, Any]) -> list[dict[str, Any]]:
    return [c for c in r.get("contacts") or [] if c.get("detection_latency_s") is not None]


def _values(contacts: Iterable[dict[str, Any]], key: str) -> list[float]:
    return [float(c[key]) for c in contacts if c.get(key) is not None]


def sensing_stats(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians and counts over every true contact of the runs, overall and per channel."""
    contacts = [c for r in records for c in _true_contacts(r)]
    per: dict[str, Any] = {}
    for ch in CHANNELS:
        cs = [c for c in contacts if c.get("method") == ch]
        lat = _values(cs, "detection_latency_s")
        per[ch] = {
            "contacts": len(cs),
            "median_latency_s": _median(lat),
            "p90_latency_s": statistics.quantiles(lat, n=10)[-1] if len(lat) >= 2 else None,
            "median_force_at_detection_n": _median(_values(cs, "force_at_detection_n")),
        }
    flights = [float(r["flight_time_s"]) for r in records if r.get("flight_time_s") is not None]
    return {
        "contacts": len(contacts),
        "median_latency_s": _median(_values(contacts, "detection_latency_s")),
        "median_force_at_detection_n": _median(_values(contacts, "force_at_detection_n")),
        "max_force_at_detection_n": max(_values(contacts, "force_at_detection_n"), default=None),
        "median_flight_time_s": _median(flights),
        "channels": per,
    }


def _fmt(v: float | None, unit: str, digits: int = 2) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}{unit}"


def sensing_table_md(records: list[dict[str, Any]]) -> str:
    """Per run: its contacts by channel, median latency and force at detection, flight time; then totals."""
    if not any(_true_contacts(r) for r in records):
        return ""
    lines = [
        "## Sensing: latency from the first true touch, the roof's force at detection, flight time",
        "",
        "| Run | Contacts (load/torque/blocked) | Median latency | Median force | Flight time |",
        "|---|---|---|---|---|",
    ]
    for r in records:
        cs = _true_contacts(r)
        counts = "/".join(str(sum(c.get("method") == ch for c in cs)) for ch in CHANNELS)
        lines.append(
            f"| {r['run_id']} | {counts} | {_fmt(_median(_values(cs, 'detection_latency_s')), ' s')} | "
            f"{_fmt(_median(_values(cs, 'force_at_detection_n')), ' N')} | "
            f"{_fmt(r.get('flight_time_s'), ' s', 1)} |"
        )
    st = sensing_stats(records)
    lines += [
        "",
        "| Channel | Contacts | Median latency | p90 latency | Median force |",
        "|---|---|---|---|---|",
    ]
    for ch in CHANNELS:
        c = st["channels"][ch]
        lat, p90 = _fmt(c["median_latency_s"], " s"), _fmt(c["p90_latency_s"], " s")
        force = _fmt(c["median_force_at_detection_n"], " N")
        lines.append(f"| {ch} | {c['contacts']} | {lat} | {p90} | {force} |")
    lines.append(
        f"| **all** | {st['contacts']} | {_fmt(st['median_latency_s'], ' s')} | | "
        f"{_fmt(st['median_force_at_detection_n'], ' N')} |"
    )
    lines += ["", f"Median flight time (take-off to disarmed): {_fmt(st['median_flight_time_s'], ' s', 1)}."]
    return "\n".join(lines) + "\n"
