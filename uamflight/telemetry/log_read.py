"""Reading a flight log, and its parts: `flight.mcap`, then `flight.1.mcap`, `flight.2.mcap`, ...

The writer (log_writer.py) starts a new part when the current one passes `log_rotate_mb`; every part is a
whole MCAP file (header, schemas, channels, metadata, summary, footer), so Foxglove opens any one alone.
Each part's metadata names its log (`log_id`, a random id of the flight) and its number (`part`); a
reader given the first file follows the parts of the same log only, never a stale `flight.1.mcap` left
by an earlier log of the same name. `read_log` / `iter_log` read the whole log, part after part,
sequentially, and stop at the first incomplete record.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import NonSeekingReader

#: the metadata record every part carries (log_writer.McapSink)
METADATA_NAME = "uamflight"


def part_path(first: str | Path, n: int) -> Path:
    """The n-th file of the log whose first file is `first` (n = 0: `first` itself)."""
    p = Path(first)
    return p if n == 0 else p.with_name(f"{p.stem}.{n}{p.suffix}")


def _metadata(path: Path) -> dict[str, str]:
    with contextlib.suppress(Exception), open(path, "rb") as f:
        for m in NonSeekingReader(f).iter_metadata():
            if m.name == METADATA_NAME:
                return dict(m.metadata)
    return {}


def parts(first: str | Path) -> Iterator[Path]:
    """The log's files in order: `first`, then each next part that exists and belongs to the same log."""
    first = Path(first)
    yield first
    log_id = _metadata(first).get("log_id")
    if not log_id:
        return  # a log without an id (one file, or an older log): no parts to follow
    n = 1
    while (p := part_path(first, n)).exists():
        meta = _metadata(p)
        if meta.get("log_id") != log_id or meta.get("part") != str(n):
            return
        yield p
        n += 1


@dataclass(frozen=True)
class LoggedMessage:
    topic: str
    t_s: float
    data: dict[str, Any]


@dataclass
class LogContents:
    messages: list[LoggedMessage] = field(default_factory=list)
    truncated: bool = False
    error: str | None = None
    profile: str = ""

    def topic(self, name: str) -> list[LoggedMessage]:
        return [m for m in self.messages if m.topic == name]


def iter_log(path: str | Path, contents: LogContents | None = None) -> Iterator[LoggedMessage]:
    """Messages in file order, across the log's part files (log_read.py); a truncated file ends at its
    last complete record (`contents.truncated`), and the log with it."""
    out = contents if contents is not None else LogContents()
    for n, part in enumerate(parts(path)):
        yield from _iter_file(part, out, header=n == 0)
        if out.truncated:
            return


def _iter_file(path: Path, out: LogContents, header: bool) -> Iterator[LoggedMessage]:
    with open(path, "rb") as f:
        if header:
            with contextlib.suppress(Exception):
                out.profile = NonSeekingReader(f).get_header().profile
            f.seek(0)
        reader = NonSeekingReader(f)  # one query per non-seeking reader
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                yield LoggedMessage(channel.topic, message.log_time * 1e-9, json.loads(message.data))
        except Exception as exc:  # any decoding error past the last good record means a cut file
            out.truncated = True
            out.error = f"{type(exc).__name__}: {exc}"
    if not out.truncated:
        # A complete file ends with the footer's magic; a file cut between chunks does not.
        with contextlib.suppress(Exception), open(path, "rb") as f:
            f.seek(-8, 2)
            out.truncated = f.read(8) != b"\x89MCAP0\r\n"


def read_log(path: str | Path) -> LogContents:
    contents = LogContents()
    contents.messages = list(iter_log(path, contents))
    return contents
