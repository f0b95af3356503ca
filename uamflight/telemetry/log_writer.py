"""The flight log's writer process: it encodes the queued records and appends them to the MCAP file.

`uamflight.telemetry.log.FlightLog` starts it (`python -m uamflight.telemetry.log_writer`) with the file
already open (its descriptor passed on the command line: an unwritable path is the caller's error, at once)
and sends it batches of records on stdin as length-prefixed pickles; the first frame is the set-up (chunk
size, metadata, the scene builder). Why a process and not a thread: in a thread the encoding, the MCAP
records and the 3-D scene took the interpreter's lock from the control loop; the in-process simulator
then ran 2.2x slower with a log than without. Here they run on another core.

It reports `written flushed errors unwritten parts error` on stdout after each cycle in which they
changed. With `rotate_bytes` a log is a series of files (log_read.py): past that size the current one
is finished (each part a whole MCAP, with every schema and channel) and the next opened. It ends at EOF on
stdin: the parent closed it at stop, or died; in both cases the file gets its summary and footer, so a
log whose app was killed is complete up to the last record handed over. SIGINT and SIGTERM are ignored
for that reason (a Ctrl-C in the terminal, systemd's stop signal to the whole unit). The file is made to
survive a SIGKILL of this process up to its last chunk, as before: chunks are small, every finished chunk
is flushed to the kernel at once, and the open chunk is closed after `flush_interval_s` of cycles.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import math
import os
import pickle
import select
import signal
import struct
import sys
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Any

from mcap.writer import CompressionType, Writer

from uamflight.osthread import name_this_thread
from uamflight.telemetry.log_encode import encode
from uamflight.telemetry.log_read import part_path
from uamflight.telemetry.messages import RAW_TOPICS, TOPICS, Msg, StreamsSample, stream_messages

if TYPE_CHECKING:
    from uamflight.telemetry.scene import SceneBuilder

logger = logging.getLogger("uamflight.telemetry.log_writer")
PROFILE = "uamflight"
#: a frame on stdin: its length (unsigned 64-bit little-endian), then the pickle of it
FRAME_HEADER = struct.Struct("<Q")
#: the record of a gyro sample and the pose read beside it (FlightLog.write_gyro_pose): two in the file
GYRO_AND_POSE = "raw/gyro+pose"
THREAD_NAME = "uam-flightlog"  # the process's name in top, ps and `uamflight bench app`


@dataclass(frozen=True)
class WriterSetup:
    """The first frame: how to write (the FlightLog's arguments)."""

    chunk_size_bytes: int
    flush_interval_s: float
    batch_wait_s: float
    metadata: dict[str, str] = field(default_factory=dict)
    scene: SceneBuilder | None = None
    # A new part file (part_path) once the current one passes this size [bytes]; 0: one file. `path` is
    # the first file's, which the parent opened; the writer opens the parts itself.
    rotate_bytes: int = 0
    path: str = ""


class McapSink:
    """The MCAP file and its channels; `write` one record, `cycle` after each batch (or an idle wait)."""

    def __init__(self, f: IO[bytes], setup: WriterSetup) -> None:
        self._setup = setup
        self._scene = setup.scene
        self.written = self.flushed = self.errors = 0
        self.unwritten = 0  # messages of the chunk that failed, then every record received after it
        self.error = ""  # why the file failed (a full disk: ENOSPC); the records are counted, not written
        self.parts = 1  # files of this log: the first, then one more each time it passes rotate_bytes
        self._pending = 0  # written but not yet in a finished chunk
        # The open chunk is closed after this many cycles (each at most batch_wait_s): no clock read.
        self._close_after = max(1, math.ceil(setup.flush_interval_s / setup.batch_wait_s))
        self._cycles_open = 0
        self._models: dict[str, type[Msg]] = {**TOPICS, **RAW_TOPICS}  # and raw topics met on the way
        self._begin(f)

    def _begin(self, f: IO[bytes]) -> None:
        """A new file of this log: header, metadata (its part number), every schema and channel."""
        self._f = f
        self._channels: dict[str, int] = {}
        self._writer = Writer(f, chunk_size=self._setup.chunk_size_bytes, compression=CompressionType.ZSTD)
        try:
            self._writer.start(profile=PROFILE, library="uamflight")
            meta = self._setup.metadata
            if meta or self.parts > 1:
                self._writer.add_metadata("uamflight", {**meta, "part": str(self.parts - 1)})
            for topic, model in self._models.items():
                self._channel(topic, model)
            if self._scene is not None:
                self._scene_channels()
            # Header, schemas and channels are readable even if we die right now.
            self._writer.flush()  # type: ignore[no-untyped-call]
            f.flush()
        except OSError as exc:
            self._fail(exc)

    def _rotate(self) -> None:
        """This file has passed rotate_bytes: finish it (summary and footer), go on in the next part."""
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._f.flush()
        self.flushed, self._pending = self.written, 0
        with contextlib.suppress(OSError):
            self._f.close()
        nxt = part_path(self._setup.path, self.parts)
        try:
            f = open(nxt, "wb")  # noqa: SIM115 -- this sink owns it until the next part or finish()
        except OSError as exc:
            self._fail(exc)
            return
        self.parts += 1
        self._begin(f)

    def _fail(self, exc: OSError) -> None:
        """The file cannot take more (a full disk, a quota, a file-size limit): stop writing, count.

        The messages of the open chunk never reach the file: from now on `written` is what it holds."""
        self.error = errno.errorcode.get(exc.errno or 0, type(exc).__name__)
        self.unwritten += self.written - self.flushed
        self.written, self._pending = self.flushed, 0
        logger.error(
            "flight log: cannot write the file (%s); it ends at its last complete chunk, the flight goes on",
            exc.strerror or exc,
        )

    def _channel(self, topic: str, model: type[Msg]) -> int:
        ch = self._channels.get(topic)
        if ch is None:
            self._models.setdefault(topic, model)
            schema = json.dumps(model.model_json_schema()).encode()
            sid = self._writer.register_schema(name=model.__name__, encoding="jsonschema", data=schema)
            ch = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self._channels[topic] = ch
        return ch

    def _scene_channels(self) -> None:
        from uamflight.telemetry.foxglove_schemas import SCHEMAS
        from uamflight.telemetry.scene import SCENE_TOPICS

        ids: dict[str, int] = {}
        for topic, name in SCENE_TOPICS.items():
            if name not in ids:
                data = json.dumps(SCHEMAS[name]).encode()
                ids[name] = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=ids[name]
            )

    def _add(self, channel: int, t_s: float, data: str) -> None:
        f = self._f
        t_ns = max(0, round(t_s * 1e9))  # as the scene stamps its headers
        before = f.tell()
        self.written += 1  # counted first: a record that fails is in written - flushed (see _fail)
        self._pending += 1
        self._writer.add_message(channel, t_ns, data.encode(), t_ns)
        if f.tell() != before:  # a chunk was finished, this record in it: hand it to the OS
            f.flush()
            self.flushed = self.written
            self._pending = 0
            rotate = self._setup.rotate_bytes
            if rotate and f.tell() >= rotate:
                self._rotate()

    def _message(self, topic: str, msg: Any) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            assert isinstance(msg, Msg), f"no channel for raw topic {topic!r}"
            channel = self._channel(topic, type(msg))
        self._add(channel, msg.t_s, encode(msg))
        if self._scene is not None and isinstance(msg, Msg):
            for s_topic, s_t, data in self._scene.feed(topic, msg):
                self._add(self._channels[s_topic], s_t, json.dumps(data))

    def write(self, topic: str, record: Any) -> None:
        if self.error:
            self.unwritten += 1
            return
        try:
            if isinstance(record, StreamsSample):  # one sample of the streams: their three messages
                for s_topic, msg in stream_messages(record):
                    self._message(s_topic, msg)
            elif topic == GYRO_AND_POSE:
                gyro, pose = record
                self._message("raw/gyro", gyro)
                self._message("raw/pose", pose)
            else:
                self._message(topic, record)
        except OSError as exc:
            self._fail(exc)
        except Exception:  # one bad message must not end the log
            self.errors += 1
            logger.exception("flight log: writing %s failed", topic)

    def cycle(self, last: bool = False) -> None:
        self._cycles_open = self._cycles_open + 1 if self._pending else 0
        if self.error or not (self._pending and (self._cycles_open >= self._close_after or last)):
            return
        try:
            self._writer.flush()  # type: ignore[no-untyped-call]  # a slow stream: close the open chunk
            self._f.flush()
        except OSError as exc:
            self._fail(exc)
            return
        self.flushed = self.written
        self._pending = self._cycles_open = 0

    def finish(self) -> None:
        self.cycle(last=True)
        if self.error:
            return  # no summary or footer: the file reads up to its last complete chunk
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._f.flush()
        except OSError as exc:
            self._fail(exc)
            return
        self.flushed = self.written
        if self.parts > 1:  # a part this sink opened (the first is its caller's)
            with contextlib.suppress(OSError):
                self._f.close()

    def report(self) -> str:
        """The line the parent reads: `written flushed errors unwritten parts error` (error `-`: none)."""
        counts = f"{self.written} {self.flushed} {self.errors} {self.unwritten} {self.parts}"
        return f"{counts} {self.error or '-'}\n"


def _read_exact(fd: int, n: int) -> bytes | None:
    """n bytes from fd, or None at EOF (a frame cut by the parent's death counts as EOF)."""
    parts, got = [], 0
    while got < n:
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            return None
        parts.append(b)
        got += len(b)
    return b"".join(parts)


def _read_frame(fd: int) -> Any:
    head = _read_exact(fd, FRAME_HEADER.size)
    if head is None:
        return None
    body = _read_exact(fd, FRAME_HEADER.unpack(head)[0])
    return None if body is None else pickle.loads(body)


def serve(in_fd: int, f: IO[bytes], report: IO[str]) -> int:
    """Write what arrives on in_fd into f until EOF; exit status 0, or 2 without a set-up frame."""
    setup = _read_frame(in_fd)
    if not isinstance(setup, WriterSetup):
        logger.error("flight log writer: no set-up frame (got %s)", type(setup).__name__)
        return 2
    sink = McapSink(f, setup)
    last = ""

    def say(line: str) -> None:
        # The parent reads when it can: a report lost to a full pipe is only a stale figure, the next
        # replaces it. A dead parent (EPIPE) must not end us before the file is finished.
        with contextlib.suppress(OSError, ValueError):
            report.write(line)
            report.flush()

    while True:
        ready, _, _ = select.select([in_fd], [], [], setup.batch_wait_s)
        batch = _read_frame(in_fd) if ready else []
        if batch is None:
            break
        for topic, record in batch:
            sink.write(topic, record)
        sink.cycle()
        now = sink.report()
        if now != last:
            say(now)
            last = now
    sink.finish()
    os.set_blocking(report.fileno(), True)  # the last report must arrive
    say(sink.report())
    return 0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    name_this_thread(THREAD_NAME)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # we end at EOF: see the module docstring
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a file-size limit: EFBIG, handled as a full disk
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    if len(args) != 1 or not args[0].isdigit():
        logger.error("usage: python -m uamflight.telemetry.log_writer FD (started by FlightLog)")
        return 2
    os.set_blocking(sys.stdout.fileno(), False)
    f = os.fdopen(int(args[0]), "wb")  # buffered: mcap's Writer mis-writes to a raw file
    try:
        return serve(sys.stdin.fileno(), f, sys.stdout)
    finally:
        with contextlib.suppress(OSError):  # a full disk: what the buffer still holds cannot go out
            f.close()


if __name__ == "__main__":
    # Run by its import name, not as __main__: the set-up frame pickles this module's WriterSetup.
    from uamflight.telemetry.log_writer import main as _main  # noqa: PLW0406

    sys.exit(_main())
