"""The flight log: an MCAP file with one JSON-schema channel per topic (telemetry and raw inputs).

Writing is off the control loop's interpreter: `write()` appends the record to a batch; every
`batch_records` records the batch is pickled (about 1.5 us a record) and written, without blocking, down
a pipe to the writer process (`uamflight.telemetry.log_writer`), which encodes the records, builds the 3-D
scene and appends them to the file this process opened. No thread of ours runs here: a sender thread
took the interpreter's lock from the loop for four times its own work (measured, issue #20), the
thread-based writer before it made a SITL run 2.2x slower. When the pipe is full the frames wait here,
`queue_depth` records at most, the oldest dropped first and counted.

A log survives its app: when this process dies, the writer reads EOF and finishes the file (summary and
footer) with every frame it got; what is lost is the open batch (under `batch_records`). A SIGKILL of the
writer itself leaves the file readable up to its last chunk; `read_log` (log_read.py) reads it
sequentially and stops at the first incomplete record. With `rotate_bytes` the log goes on in part
files past that size (`flight.1.mcap`, ...), each a whole MCAP; `read_log` follows them.
"""

from __future__ import annotations

import contextlib
import copyreg
import dataclasses
import fcntl
import io
import logging
import operator
import os
import pickle
import select
import subprocess
import sys
import threading
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uamflight.ports import ArmsSample, GyroSample, JointState, MotorSample, VehicleState
from uamflight.telemetry.log_read import LogContents, LoggedMessage, iter_log, read_log
from uamflight.telemetry.log_writer import FRAME_HEADER, GYRO_AND_POSE, PROFILE, WriterSetup
from uamflight.telemetry.messages import GyroMsg, MotorsMsg, Msg, PoseMsg, StreamsSample

if TYPE_CHECKING:
    from uamflight.telemetry.scene import SceneBuilder

logger = logging.getLogger(__name__)
__all__ = ["PROFILE", "FlightLog", "LogContents", "LogStats", "LoggedMessage", "iter_log", "read_log"]
#: What a record is queued as: a telemetry message, a port sample for a raw topic (log_encode) or a
#: sample of the streams (the writer makes their messages).
Record = (
    Msg
    | GyroSample
    | MotorSample
    | ArmsSample
    | VehicleState
    | StreamsSample
    | tuple[GyroSample, VehicleState]
)
# How long stop() waits for the writer to finish the file (the last chunk, the summary and footer: seconds
# for a long log on a busy machine); systemd gives the whole service 120 s to stop (TimeoutStopSec).
FINISH_WAIT_S = 30.0
_PIPE_BYTES = 1 << 20  # asked of the kernel for the pipe (Linux's default ceiling); 64 KiB if refused
_F_SETPIPE_SZ = 1031


def _by_fields(cls: type) -> Callable[[Any], tuple[type, tuple[Any, ...]]]:
    get = operator.attrgetter(*(f.name for f in dataclasses.fields(cls)))
    return lambda obj: (cls, get(obj))


# A frozen slotted dataclass pickles through a Python-level __getstate__ (3.4 us a record over a
# mission's mix); rebuilt from its fields in order, 0.9 us. This is the sender's time under the GIL.
_REDUCERS = copyreg.dispatch_table.copy()
_REDUCERS.update(
    {
        cls: _by_fields(cls)
        for cls in (GyroSample, MotorSample, VehicleState, ArmsSample, JointState, StreamsSample)
    }
)


class LogWriterError(OSError):
    """The writer process could not be started."""


@dataclass
class LogStats:
    queued: int = 0
    written: int = 0  # the writer's figures, as it last reported them
    dropped: int = 0  # records dropped here: the writer fell behind by more than queue_depth
    flushed: int = 0  # records inside chunks that are already in the file
    errors: int = 0
    writer_lost: int = 0  # records not handed over because the writer process had died
    unwritten: int = 0  # not in the file because it failed (a full disk): its open chunk's, and after
    write_error: str = ""  # why the file failed, as an errno name (ENOSPC, EFBIG, ...); "" while it works
    parts: int = 1  # files the log is in (log_rotate_mb: log_read.py)

    @property
    def lost(self) -> int:
        """Every record that is not in the file for a reason of the log's own (health's `log_drops`)."""
        return self.dropped + self.writer_lost + self.unwritten

    def summary(self) -> dict[str, object]:
        """For a run's summary: is the log whole, and if not, what it lacks and why."""
        return {
            "complete": self.lost == 0 and not self.write_error,
            "records_queued": self.queued,
            "messages_written": self.written,
            "dropped": self.dropped,
            "writer_lost": self.writer_lost,
            "unwritten": self.unwritten,
            "write_error": self.write_error or None,
            "parts": self.parts,
        }


@dataclass
class _Frame:
    data: memoryview
    records: int
    sent: int = 0  # bytes of it already in the pipe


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
        batch_records: int = 256,
        metadata: dict[str, str] | None = None,
        scene: SceneBuilder | None = None,
        rotate_bytes: int = 0,
    ) -> None:
        """`scene`: also write the Foxglove 3-D scene (`/tf`, `/scene/*`), built in the writer process;
        `batch_wait_s` and `flush_interval_s` pace the writer (its idle cycle, its open chunk's age);
        `rotate_bytes`: go on in a new part file past this size (log_read.py; 0: one file)."""
        self.path = Path(path)
        self._setup = WriterSetup(
            chunk_size_bytes=chunk_size_bytes,
            flush_interval_s=flush_interval_s,
            batch_wait_s=min(batch_wait_s, flush_interval_s),
            # The log's id ties its part files together (a reader never follows a stale part).
            metadata={**(metadata or {}), "log_id": uuid.uuid4().hex},
            scene=scene,
            rotate_bytes=max(0, rotate_bytes),
            path=str(self.path),
        )
        self._depth = max(1, queue_depth)
        self._batch_records = max(1, min(batch_records, self._depth // 4 or 1))
        self._batch: list[tuple[str, Record]] = []
        self._frames: deque[_Frame] = deque()
        self._waiting = 0  # records in self._frames
        self._lock = threading.Lock()  # write() is the loop's; the lock keeps a second caller safe
        self._proc: subprocess.Popen[bytes] | None = None
        self._fd = -1  # the pipe to the writer (non-blocking)
        self._report_fd = -1
        self._report_tail = b""
        self._lost = False
        self._stats = LogStats()

    @property
    def stats(self) -> LogStats:
        self._read_reports()
        return self._stats

    @property
    def writer_pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def start(self) -> None:
        """Open the file (OSError here: not writable) and start the writer process."""
        if self._proc is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            cmd = [sys.executable, "-m", "uamflight.telemetry.log_writer", str(fd)]
            # A session of its own: a Ctrl-C in the terminal must not cut the log (it ends at EOF).
            proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, pass_fds=(fd,), start_new_session=True
            )
        except OSError as exc:
            raise LogWriterError(f"cannot start the flight log writer ({sys.executable}): {exc}") from exc
        finally:
            os.close(fd)  # the writer has its own copy
        assert proc.stdin is not None and proc.stdout is not None
        self._proc = proc
        self._fd, self._report_fd = proc.stdin.fileno(), proc.stdout.fileno()
        with contextlib.suppress(OSError):  # a bigger pipe absorbs the writer's start-up
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, _PIPE_BYTES)
        os.set_blocking(self._fd, False)
        os.set_blocking(self._report_fd, False)
        self._queue_frame(self._setup, 0)
        self._pump()

    def stop(self, timeout_s: float = 5.0, finish_s: float = FINISH_WAIT_S) -> None:
        """Hand over everything queued (given up on when the writer takes nothing for `timeout_s`); wait
        up to `finish_s` for it to finish the file. One that takes longer is not killed: it finishes on
        its own (its own session: a log outlives its app), but this log is not called whole
        (`write_error` ETIMEDOUT); one that ended before finishing it is WRITER_DIED."""
        proc = self._proc
        if proc is None:
            return
        with self._lock:
            self._seal()
        # No clock: the writer is given up on when it takes nothing for timeout_s (a real process, so
        # the waits are the OS's own timeouts, in SITL too).
        while self._frames and not self._lost:
            _, writable, _ = select.select([], [self._fd], [], timeout_s)
            if not writable:
                break
            with self._lock:
                self._pump()
        if self._frames:
            self._count_lost("did not take the last %d records in time")
        assert proc.stdin is not None
        with contextlib.suppress(OSError):
            proc.stdin.close()  # EOF: the writer finishes the file
        st = self._stats
        try:
            proc.wait(finish_s)
        except subprocess.TimeoutExpired:
            # Killing it would leave the file without its end (found by a soak on a loaded machine: an
            # 80 MB log, the writer killed after 5 s, the summary still saying "complete").
            logger.error(  # noqa: TRY400
                "flight log: the writer has not finished %s in %.0f s; it goes on alone", self.path, finish_s
            )
            st.write_error = st.write_error or "ETIMEDOUT"
        for _ in range(1000):  # the writer has exited: its reports end at EOF
            if self._report_fd < 0 or proc.returncode is None:
                break
            self._read_reports()
        if proc.stdout is not None:
            proc.stdout.close()
        self._report_fd = -1
        if proc.returncode not in (0, None):
            logger.error("flight log: the writer of %s ended with status %s", self.path, proc.returncode)
            # What it had not flushed is not in the file, nor its summary and footer.
            st.unwritten += max(0, st.written - st.flushed)
            st.write_error = st.write_error or "WRITER_DIED"
        self._proc = None

    def __enter__(self) -> FlightLog:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- the control path ------------------------------------------------------------------------------

    def write(self, topic: str, msg: Record) -> bool:
        """Queue one record (a message, a port sample on a raw topic, a streams sample: the writer
        encodes them); False when the writer is behind and older records were dropped for it."""
        with self._lock:
            batch = self._batch
            batch.append((topic, msg))
            self._stats.queued += 1
            if len(batch) < self._batch_records:
                return True
            dropped = self._stats.dropped
            self._seal()
            self._pump()
            return self._stats.dropped == dropped

    def write_gyro_pose(self, gyro: GyroSample, pose: VehicleState) -> bool:
        """A gyro sample and the pose read beside it: one record here, the two raw records in the file."""
        return self.write(GYRO_AND_POSE, (gyro, pose))

    def write_gyro(self, t_s: float, w_body_rad_s: tuple[float, float, float]) -> bool:
        return self.write("raw/gyro", GyroMsg.model_construct(t_s=t_s, w_body_rad_s=w_body_rad_s))

    def write_motors(self, t_s: float, u: tuple[float, ...]) -> bool:
        return self.write("raw/motors", MotorsMsg.model_construct(t_s=t_s, u=u))

    def write_pose(self, msg: PoseMsg) -> bool:
        return self.write("raw/pose", msg)

    # --- frames (under the lock) -----------------------------------------------------------------------

    def _queue_frame(self, obj: object, records: int) -> None:
        buf = io.BytesIO()
        buf.write(FRAME_HEADER.pack(0))
        pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
        pickler.dispatch_table = _REDUCERS
        pickler.dump(obj)
        data = buf.getbuffer()
        FRAME_HEADER.pack_into(data, 0, len(data) - FRAME_HEADER.size)
        self._frames.append(_Frame(data, records))
        self._waiting += records

    def _seal(self) -> None:
        if self._batch and not self._lost:
            self._queue_frame(self._batch, len(self._batch))
            self._batch = []
            # Behind by more than the depth: drop whole frames, oldest first, never one half sent.
            frames = self._frames
            while self._waiting > self._depth and len(frames) > 1:
                k = 1 if frames[0].sent else 0
                old = frames[k]
                del frames[k]
                self._waiting -= old.records
                self._stats.dropped += old.records
        elif self._lost:
            self._stats.writer_lost += len(self._batch)
            self._batch = []

    def _pump(self) -> None:
        """Write frames until the pipe is full (never blocks); read the writer's reports."""
        frames, fd = self._frames, self._fd
        try:
            while frames:
                f = frames[0]
                f.sent += os.write(fd, f.data[f.sent :])
                if f.sent < len(f.data):
                    break
                frames.popleft()
                self._waiting -= f.records
        except BlockingIOError:
            pass
        except OSError as exc:  # EPIPE: the writer is gone
            self._lost = True
            logger.error("flight log: the writer of %s is gone (%s); logging stops", self.path, exc)  # noqa: TRY400
            self._count_lost("")
        self._read_reports()

    def _count_lost(self, why: str) -> None:
        n = self._waiting
        self._stats.writer_lost += n
        self._frames.clear()
        self._waiting = 0
        if why and n:
            logger.error("flight log: the writer of %s " + why, self.path, n)

    def _read_reports(self) -> None:
        """The writer's last `written flushed errors unwritten error` line (one after each cycle)."""
        if self._report_fd < 0:
            return
        try:
            data = os.read(self._report_fd, 65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._report_fd = -1  # EOF: the writer has ended
            return
        lines = (self._report_tail + data).split(b"\n")
        self._report_tail = lines[-1]
        for line in reversed(lines[:-1]):
            fields = line.split()
            if len(fields) == 6 and all(f.isdigit() for f in fields[:5]):
                st = self._stats
                st.written, st.flushed, st.errors, st.unwritten, st.parts = (int(f) for f in fields[:5])
                st.write_error = "" if fields[5] == b"-" else fields[5].decode(errors="replace")
                return
