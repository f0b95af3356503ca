"""The flight log: an MCAP file with one JSON-schema channel per topic (telemetry and raw inputs).

Writing is off the control path: `write()` is a bounded hand-off (drop-oldest, drops counted) to a daemon
writer thread that encodes and appends in batches: it wakes every `batch_wait_s` or when `wake_batch`
messages are queued, not per message (a thread wake-up per message, about 700 a second in flight).
The file is made to survive SIGKILL up to its last chunk: chunks are small, every finished chunk is
flushed to the kernel at once (it then survives the process) and the writer also closes the open chunk
within `flush_interval_s` when the stream is slow. A killed log has no summary or footer;
`read_log` reads it sequentially and stops at the first incomplete record.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import threading
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from uamflight.osthread import name_this_thread
from uamflight.ports import ArmsSample, GyroSample, MotorSample, VehicleState
from uamflight.telemetry.log_encode import encode
from uamflight.telemetry.messages import RAW_TOPICS, TOPICS, GyroMsg, MotorsMsg, Msg, PoseMsg

if TYPE_CHECKING:
    from uamflight.telemetry.scene import SceneBuilder

logger = logging.getLogger(__name__)
PROFILE = "uamflight"
#: What a record is queued as: a telemetry message, or a port sample for a raw topic (log_encode).
Record = Msg | GyroSample | MotorSample | ArmsSample | VehicleState


@dataclass
class LogStats:
    queued: int = 0
    written: int = 0
    dropped: int = 0
    flushed: int = 0  # messages inside chunks that are already in the file
    errors: int = 0


class FlightLog:
    """`with FlightLog(path) as log: log.write("observer", msg)`; see the module docstring."""

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size_bytes: int = 16_384,
        queue_depth: int = 16_384,
        flush_interval_s: float = 0.5,
        batch_wait_s: float = 0.1,
        wake_batch: int = 512,
        metadata: dict[str, str] | None = None,
        scene: SceneBuilder | None = None,
    ) -> None:
        """`scene`: also write the Foxglove 3-D scene (`/tf`, `/scene/*`), built on the writer thread."""
        self.path = Path(path)
        self._scene = scene
        self._chunk_size = chunk_size_bytes
        self._flush_interval_s = flush_interval_s
        self._batch_wait_s = min(batch_wait_s, flush_interval_s)
        self._wake_batch = max(1, min(wake_batch, queue_depth // 4))
        self._metadata = dict(metadata or {})
        self._queue: deque[tuple[str, Record]] = deque(maxlen=queue_depth)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self.stats = LogStats()

    def start(self) -> None:
        if self._thread is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Buffered (mcap's Writer mis-writes to a raw unbuffered file); the writer thread flushes the
        # buffer to the OS after every finished chunk, so a SIGKILL loses at most the open chunk.
        self._file = open(self.path, "wb")  # noqa: SIM115 - owned until stop()
        self._writer = Writer(self._file, chunk_size=self._chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="uamflight")
        if self._metadata:
            self._writer.add_metadata("uamflight", self._metadata)
        for topic, model in {**TOPICS, **RAW_TOPICS}.items():
            self._channel(topic, model)
        if self._scene is not None:
            self._scene_channels()
        # Header, schemas and channels are readable even if we die right now.
        self._writer.flush()  # type: ignore[no-untyped-call]
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name=f"flightlog[{self.path.name}]", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Write everything queued, the summary and the footer; close the file."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._stopping.set()
        self._wake.set()
        thread.join(timeout_s)
        if self._writer is not None:
            self._writer.finish()  # type: ignore[no-untyped-call]
        if self._file is not None:
            self._file.close()
        self._writer, self._file = None, None

    def __enter__(self) -> FlightLog:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- the control path ------------------------------------------------------------------------------

    def write(self, topic: str, msg: Record) -> bool:
        """Queue one message (or, on a raw topic, the port sample itself: it is encoded on the writer
        thread); False when the queue was full and the oldest message was dropped."""
        with self._lock:
            full = len(self._queue) == self._queue.maxlen
            if full:
                self.stats.dropped += 1
            self._queue.append((topic, msg))
            self.stats.queued += 1
            wake = len(self._queue) >= self._wake_batch
        if wake and not self._wake.is_set():
            self._wake.set()
        return not full

    def write_gyro(self, t_s: float, w_body_rad_s: tuple[float, float, float]) -> bool:
        return self.write("raw/gyro", GyroMsg.model_construct(t_s=t_s, w_body_rad_s=w_body_rad_s))

    def write_motors(self, t_s: float, u: tuple[float, ...]) -> bool:
        return self.write("raw/motors", MotorsMsg.model_construct(t_s=t_s, u=u))

    def write_pose(self, msg: PoseMsg) -> bool:
        return self.write("raw/pose", msg)

    # --- writer thread ---------------------------------------------------------------------------------

    def _channel(self, topic: str, model: type[Msg]) -> int:
        ch = self._channels.get(topic)
        if ch is None:
            assert self._writer is not None
            schema = json.dumps(model.model_json_schema()).encode()
            sid = self._writer.register_schema(name=model.__name__, encoding="jsonschema", data=schema)
            ch = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self._channels[topic] = ch
        return ch

    def _scene_channels(self) -> None:
        from uamflight.telemetry.foxglove_schemas import SCHEMAS
        from uamflight.telemetry.scene import SCENE_TOPICS

        assert self._writer is not None
        ids: dict[str, int] = {}
        for topic, name in SCENE_TOPICS.items():
            if name not in ids:
                data = json.dumps(SCHEMAS[name]).encode()
                ids[name] = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=ids[name]
            )

    def _take_all(self) -> deque[tuple[str, Record]]:
        with self._lock:
            batch, self._queue = self._queue, deque(maxlen=self._queue.maxlen)
        return batch

    def _add(self, channel: int, t_s: float, data: str, pending: int) -> int:
        """Append one record (the writer thread); the count of records not yet in a finished chunk."""
        assert self._writer is not None and self._file is not None
        f = self._file
        t_ns = max(0, round(t_s * 1e9))  # as the scene stamps its headers
        before = f.tell()
        self._writer.add_message(channel, t_ns, data.encode(), t_ns)
        self.stats.written += 1
        if f.tell() != before:  # a chunk was finished, this record in it: hand it to the OS
            f.flush()
            self.stats.flushed = self.stats.written
            return 0
        return pending + 1

    def _run(self) -> None:
        name_this_thread("uam-flightlog")
        writer, f = self._writer, self._file
        assert writer is not None and f is not None
        scene = self._scene
        pending = 0  # written but not yet in a finished chunk
        # The open chunk is closed after this many of the writer's cycles (each at most batch_wait_s): no
        # clock read, the Event's timeout paces it.
        close_after = max(1, math.ceil(self._flush_interval_s / self._batch_wait_s))
        cycles_open = 0
        while True:
            self._wake.wait(self._batch_wait_s)
            self._wake.clear()
            stopping = self._stopping.is_set()  # read before the take: what was queued before stop() is in it
            for topic, msg in self._take_all():
                try:
                    channel = self._channels.get(topic)
                    if channel is None:
                        assert isinstance(msg, Msg), f"no channel for raw topic {topic!r}"
                        channel = self._channel(topic, type(msg))
                    pending = self._add(channel, msg.t_s, encode(msg), pending)
                    if scene is not None and isinstance(msg, Msg):
                        for s_topic, s_t, data in scene.feed(topic, msg):
                            pending = self._add(self._channels[s_topic], s_t, json.dumps(data), pending)
                except Exception:  # one bad message must not end the log
                    self.stats.errors += 1
                    logger.exception("flight log: writing %s failed", topic)
            cycles_open = cycles_open + 1 if pending else 0
            if pending and (cycles_open >= close_after or stopping):
                writer.flush()  # type: ignore[no-untyped-call]  # a slow stream: close the open chunk
                self.stats.flushed = self.stats.written
                pending = cycles_open = 0
            if stopping:
                return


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
    """Messages in file order; a truncated file ends at its last complete record (`contents.truncated`)."""
    out = contents if contents is not None else LogContents()
    with open(path, "rb") as f:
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
