"""A flight log rotated by size (issue #21's soak): part files, each a whole MCAP, read back as one log."""

from __future__ import annotations

import itertools
from pathlib import Path

from mcap.reader import make_reader

from uamflight.telemetry.log import FlightLog, read_log
from uamflight.telemetry.log_read import part_path, parts
from uamflight.telemetry.messages import ArmsMsg

from .test_zenoh import J

MAGIC = b"\x89MCAP0\r\n"


def _fly(path: Path, n: int, rotate_bytes: int, t0: float = 0.0) -> FlightLog:
    with FlightLog(path, queue_depth=4 * n, rotate_bytes=rotate_bytes, metadata={"vehicle": "v1"}) as log:
        for k in range(n):
            t = t0 + k * 0.004
            log.write_gyro(t, (0.001 * k, 0.2, 0.3))
            log.write("raw/arms", ArmsMsg(t_s=t, right=J, left=J))
            if k % 4 == 0:
                log.write_motors(t, (0.5, 0.5, 0.51, 0.49))
    return log


def test_a_log_past_its_size_goes_on_in_parts_each_a_whole_file_and_reads_back_whole(tmp_path: Path) -> None:
    path = tmp_path / "soak.mcap"
    n = 20_000
    log = _fly(path, n, rotate_bytes=150_000)
    files = list(parts(path))
    assert len(files) >= 3 and log.stats.parts == len(files), (files, log.stats)
    assert files[1] == tmp_path / "soak.1.mcap" == part_path(path, 1)
    for n_part, f in enumerate(files):
        data = f.read_bytes()
        assert data.endswith(MAGIC) and len(data) < 150_000 + 64 * 1024  # finished; one chunk over at most
        with open(f, "rb") as fh:  # alone: schemas, channels, metadata, summary (Foxglove opens it)
            reader = make_reader(fh)
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            topics = {c.topic for c in summary.channels.values()}
            assert {"raw/gyro", "raw/arms", "raw/motors"} <= topics
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
            assert meta["uamflight"]["part"] == str(n_part) and meta["uamflight"]["vehicle"] == "v1"
    contents = read_log(path)
    assert not contents.truncated
    gyro = contents.topic("raw/gyro")
    assert len(gyro) == n and all(b.t_s > a.t_s for a, b in itertools.pairwise(gyro))
    assert len(contents.topic("raw/arms")) == n and len(contents.topic("raw/motors")) == n // 4
    assert log.stats.written == len(contents.messages) and log.stats.summary()["complete"] is True
    assert log.stats.summary()["parts"] == len(files)


def test_a_stale_part_of_an_earlier_log_of_the_same_name_is_not_followed(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    _fly(path, 20_000, rotate_bytes=150_000)
    assert part_path(path, 1).exists()
    _fly(path, 500, rotate_bytes=0, t0=100.0)  # the same name, one short file: .1.mcap is the old log's
    contents = read_log(path)
    assert list(parts(path)) == [path]
    assert len(contents.topic("raw/gyro")) == 500 and contents.topic("raw/gyro")[0].t_s == 100.0


def test_a_log_that_cannot_open_its_next_part_says_why_and_keeps_what_it_wrote(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    part_path(path, 1).mkdir()  # the next part's name is taken by a directory: open() fails
    log = _fly(path, 20_000, rotate_bytes=150_000)
    st = log.stats
    assert st.write_error == "EISDIR" and st.parts == 1 and st.unwritten > 0
    contents = read_log(path)
    assert not contents.truncated  # the first part was finished before the next was tried
    assert len(contents.messages) == st.written and st.written + st.unwritten == st.queued
