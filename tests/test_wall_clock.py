"""The wall clock never times anything on the drone (issue #21: an NTP step of an hour mid-flight must
not be noticed): no module of `uamflight` reads it, except where the wall time itself is the datum.

A static check over the source (an AST walk, so a renamed import does not hide a call): `time.time`,
`time.time_ns`, `datetime.now`/`utcnow`/`today` and `date.today`. Timers use the mission's Clock,
`time.monotonic` or the loop's time; the flight log's times are the mission clock's.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "uamflight"
WALL = {("time", "time"), ("time", "time_ns"), ("datetime", "now"), ("datetime", "utcnow")}
WALL |= {("datetime", "today"), ("date", "today")}
# Where the wall time is the datum itself, not a timer (each says why in the code).
ALLOWED = {
    "preflight/gather.py": 1,  # the clock is a checklist item: flight logs are named and stamped by it
    "app.py": 1,  # the flight log's file name
}


def _wall_calls(tree: ast.AST) -> list[int]:
    """Line numbers of wall-clock calls: `time.time()`, `datetime.now(...)`, and the same names
    imported bare (`from time import time`)."""
    bare: dict[str, tuple[str, str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module in {"time", "datetime"}:
            for a in node.names:
                if (node.module, a.name) in WALL or a.name in {"datetime", "date"}:
                    bare[a.asname or a.name] = (node.module, a.name)
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
            owner = bare.get(f.value.id, ("", f.value.id))[1]
            if (owner, f.attr) in WALL:
                lines.append(node.lineno)
        elif isinstance(f, ast.Attribute) and isinstance(f.value, ast.Attribute):  # dt.datetime.now()
            if (f.value.attr, f.attr) in WALL:
                lines.append(node.lineno)
        elif isinstance(f, ast.Name) and f.id in bare and bare[f.id] in WALL:
            lines.append(node.lineno)
    return lines


def test_no_module_on_the_drone_reads_the_wall_clock_but_the_allowed_ones() -> None:
    found: dict[str, list[int]] = {}
    for path in sorted(ROOT.rglob("*.py")):
        lines = _wall_calls(ast.parse(path.read_text(), str(path)))
        if lines:
            found[path.relative_to(ROOT).as_posix()] = lines
    extra = {p: ls for p, ls in found.items() if len(ls) > ALLOWED.get(p, 0)}
    assert not extra, f"wall-clock reads outside the allowlist (use the Clock or time.monotonic): {extra}"
    assert set(found) == set(ALLOWED), (
        f"allowlist entries with no wall-clock read left: {set(ALLOWED) - set(found)}"
    )


def test_the_check_sees_each_spelling() -> None:
    src = """
import time
import datetime as dt
from time import time as now
from datetime import datetime, date
time.time(); now(); datetime.now(); date.today(); time.monotonic(); datetime.utcnow()
dt.datetime.now(); dt.timedelta(1)
"""
    assert len(_wall_calls(ast.parse(src))) == 6
