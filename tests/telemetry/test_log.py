"""The MCAP flight log: round trip of every topic, a log whose app or writer was SIGKILLed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from uamflight.telemetry.log import FlightLog, read_log
from uamflight.telemetry.messages import RAW_TOPICS, TOPICS, ArmsMsg, GyroMsg, MotorsMsg, PoseMsg

from .test_zenoh import J, _event, _stream


def test_stop_writes_a_backlog_the_writer_had_not_reached(tmp_path: Path) -> None:
    """A producer faster than the writer (the in-process sim at 15x real time): everything queued before
    stop() is in the file, in order. (Found: a batch writer that returned at stop after its last batch
    lost the rest; an exact replay then dropped 47 fewer gyro spikes than the flight had.)"""
    path = tmp_path / "burst.mcap"
    n = 30_000
    with FlightLog(path, queue_depth=2 * n) as log:
        for k in range(n):
            log.write_gyro(k * 0.004, (0.1, 0.2, 0.3))
    assert log.stats.written == n and log.stats.dropped == 0
    got = read_log(path).topic("raw/gyro")
    assert len(got) == n and got[-1].t_s == (n - 1) * 0.004


def test_every_written_message_is_in_the_log(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    written = []
    with FlightLog(path, metadata={"vehicle_id": "v1"}) as log:
        for k in range(50):
            t = k * 0.01
            for topic in ("observer", "state", "arms", "health"):
                written.append((topic, _stream(topic, t)))
            for topic in ("contact", "surface", "landing", "log"):
                written.append((topic, _event(topic, t)))
            written.append(("raw/gyro", GyroMsg(t_s=t, w_body_rad_s=(0.01 * k, 0.0, -0.02))))
            written.append(("raw/motors", MotorsMsg(t_s=t, u=(0.5, 0.5, 0.51, 0.49))))
            written.append(("raw/arms", ArmsMsg(t_s=t, right=J, left=J)))
            written.append(
                ("raw/pose", PoseMsg(t_s=t, pos_ned_m=(1, 0, -1), vel_ned_m_s=(0, 0, 0), q_wxyz=(1, 0, 0, 0)))
            )
        for topic, msg in written:
            assert log.write(topic, msg)
    assert log.stats.dropped == 0 and log.stats.errors == 0
    contents = read_log(path)
    assert not contents.truncated and contents.profile == "uamflight"
    assert len(contents.messages) == len(written)
    models = {**TOPICS, **RAW_TOPICS}
    for (topic, msg), got in zip(written, contents.messages, strict=True):
        assert got.topic == topic
        assert models[topic].model_validate(got.data) == msg
        assert abs(got.t_s - msg.t_s) < 1e-9


_APP = textwrap.dedent(
    """
    import sys, time
    from uamflight.telemetry.log import FlightLog
    from uamflight.telemetry.messages import GyroMsg
    log = FlightLog(sys.argv[1], chunk_size_bytes=4096)
    log.start()
    k = 0
    while True:  # until killed
        log.write("raw/gyro", GyroMsg.model_construct(t_s=k * 0.004, w_body_rad_s=(float(k), 0.0, 0.0)))
        k += 1
        if k % 50 == 0:
            print(log.writer_pid, log.stats.flushed, flush=True)
            time.sleep(0.005)
    """
)


def _app_until_flushed(path: Path, n: int) -> tuple[subprocess.Popen[str], int, int]:
    """The app above, run until its writer reports n records in finished chunks: (app, writer pid, n)."""
    proc = subprocess.Popen([sys.executable, "-c", _APP, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    pid = flushed = 0
    for line in proc.stdout:
        pid, flushed = (int(x) for x in line.split())
        if flushed >= n:
            break
    return proc, pid, flushed


def _gyro_xs(path: Path) -> tuple[list[float], bool]:
    contents = read_log(path)
    return [m.data["w_body_rad_s"][0] for m in contents.messages], contents.truncated


def test_log_of_a_sigkilled_app_is_finished_by_its_writer(tmp_path: Path) -> None:
    """The writer is its own process: the app's death is EOF to it, and it writes the summary and the
    footer after the last record it was handed."""
    path = tmp_path / "app-killed.mcap"
    proc, _pid, flushed = _app_until_flushed(path, 2000)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    assert flushed >= 2000, "writer never flushed"
    deadline = time.monotonic() + 20.0
    while (truncated := _gyro_xs(path)[1]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not truncated, "the writer did not finish the file after the app died"
    xs, _ = _gyro_xs(path)
    assert len(xs) >= flushed and xs == [float(k) for k in range(len(xs))]


def test_log_of_a_sigkilled_writer_reads_up_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "writer-killed.mcap"
    proc, pid, flushed = _app_until_flushed(path, 2000)
    try:
        os.kill(pid, signal.SIGKILL)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert flushed >= 2000, "writer never flushed"
    xs, truncated = _gyro_xs(path)
    assert truncated  # no summary, no footer
    # Everything in finished chunks is there, in order, with nothing missing before it.
    assert len(xs) >= flushed
    assert xs == [float(k) for k in range(len(xs))]


def test_raw_samples_are_logged_as_their_messages_would_be(tmp_path: Path) -> None:
    """The tap queues the port samples; the writer must write the very JSON of their messages (exact
    replay compares the floats bit for bit), a non-finite value as null like pydantic."""
    import json
    import math
    import random

    from uamflight.ports import ArmsSample, GyroSample, JointState, MotorSample, VehicleState
    from uamflight.telemetry.log_encode import encode

    rnd = random.Random(5)

    def v3() -> tuple[float, float, float]:
        return (rnd.uniform(-3, 3), rnd.gauss(0, 1e-7), rnd.uniform(-1e6, 1e6))

    def js(side: str) -> JointState:
        return JointState(side, rnd.random(), v3(), v3(), v3(), (31.5, 32, 40.25), (0, 4, 1))  # type: ignore[arg-type]

    cases: list[tuple[object, object]] = []
    for _ in range(200):
        t = rnd.uniform(0, 600)
        g = GyroSample(t, *v3())
        m = MotorSample(t, tuple(rnd.random() for _ in range(4)))
        a = ArmsSample(t, js("right"), js("left"))
        s = VehicleState(t, v3(), v3(), (1.0, 0.0, 0.0, 0.0), True, False, "offboard")
        cases += [
            (g, GyroMsg.from_sample(g)),
            (m, MotorsMsg.from_sample(m)),
            (a, ArmsMsg.from_sample(a)),
            (s, PoseMsg.from_vehicle_state(s)),
        ]
    nan = GyroSample(1.0, math.nan, math.inf, 0.5)
    cases.append((nan, GyroMsg.from_sample(nan)))
    for sample, msg in cases:
        assert json.loads(encode(sample)) == json.loads(msg.model_dump_json()), sample  # type: ignore[attr-defined]
    assert json.loads(encode(nan))["w_body_rad_s"] == [None, None, 0.5]
    path = tmp_path / "raw.mcap"
    topic = {
        GyroSample: "raw/gyro",
        MotorSample: "raw/motors",
        ArmsSample: "raw/arms",
        VehicleState: "raw/pose",
    }
    with FlightLog(path) as log:
        for sample, _ in cases:
            log.write(topic[type(sample)], sample)  # type: ignore[arg-type]
    got = read_log(path).messages
    assert [m.data for m in got] == [json.loads(msg.model_dump_json()) for _, msg in cases]  # type: ignore[attr-defined]


def test_a_writer_behind_drops_the_oldest_records_whole_frames_and_counts_them(tmp_path: Path) -> None:
    """The writer stopped (SIGSTOP): the pipe fills, then the frames wait here up to queue_depth records;
    beyond that the oldest frames go, counted, and write() never blocks the loop. What is kept arrives in
    order, the newest records among it."""
    path = tmp_path / "behind.mcap"
    n = 60_000
    log = FlightLog(path, queue_depth=2_000, batch_records=100)
    log.start()
    pid = log.writer_pid
    assert pid is not None
    os.kill(pid, signal.SIGSTOP)
    try:
        refused = sum(not log.write_gyro(k * 0.004, (float(k), 0.0, 0.0)) for k in range(n))
    finally:
        os.kill(pid, signal.SIGCONT)
    log.stop(timeout_s=60.0)
    assert refused > 0 and log.stats.dropped > 0 and log.stats.writer_lost == 0
    xs, truncated = _gyro_xs(path)
    assert not truncated and len(xs) == n - log.stats.dropped
    assert xs == sorted(xs) and xs[-1] == float(n - 1)
    assert log.stats.dropped % 100 == 0  # whole frames: no half-sent frame was cut


def test_a_dead_writer_ends_the_log_quietly_and_counts_what_it_lost(tmp_path: Path) -> None:
    path = tmp_path / "dead.mcap"
    log = FlightLog(path, batch_records=50)
    log.start()
    for k in range(200):
        log.write_gyro(k * 0.004, (0.0, 0.0, 0.0))
    pid = log.writer_pid
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    for k in range(200, 20_000):  # no exception on the control path
        log.write_gyro(k * 0.004, (0.0, 0.0, 0.0))
    log.stop(timeout_s=10.0)
    assert log.stats.writer_lost > 0
    assert log.stats.writer_lost + log.stats.dropped + len(_gyro_xs(path)[0]) <= 20_000


def test_a_full_disk_before_the_flight_is_reported_and_never_raised(tmp_path: Path) -> None:
    """/dev/full takes the open and fails every write with ENOSPC, as a full log partition does."""
    log = FlightLog("/dev/full", batch_records=100)
    log.start()
    for k in range(5_000):
        assert log.write_gyro(k * 0.004, (0.0, 0.0, 0.0))
    log.stop(timeout_s=10.0)
    st = log.stats
    assert st.write_error == "ENOSPC" and st.unwritten == 5_000 and st.lost == 5_000
    assert st.written == 0 and st.writer_lost == 0


def test_a_disk_filling_in_flight_leaves_the_log_readable_to_its_last_chunk(tmp_path: Path) -> None:
    """A file-size limit on the writer (RLIMIT_FSIZE: EFBIG, as a quota's EDQUOT or a full disk's ENOSPC)
    set after the file's start: the writer stops writing, counts the rest, and ends normally."""
    import resource

    path = tmp_path / "filling.mcap"
    n = 50_000
    log = FlightLog(path, chunk_size_bytes=4096, batch_records=100, queue_depth=2 * n)
    log.start()
    pid = log.writer_pid
    assert pid is not None
    limit = 64 * 1024
    resource.prlimit(pid, resource.RLIMIT_FSIZE, (limit, limit))
    for k in range(n):
        log.write_gyro(k * 0.004, (float(k), 0.0, 0.0))
    log.stop(timeout_s=30.0)
    st = log.stats
    assert st.write_error == "EFBIG" and st.unwritten > 0 and st.lost == st.unwritten
    xs, truncated = _gyro_xs(path)
    assert truncated and 0 < len(xs) < n and path.stat().st_size <= limit
    assert xs == [float(k) for k in range(len(xs))]  # in order, nothing missing before the cut
    assert len(xs) == st.written == st.flushed and st.written + st.unwritten == n


def test_the_writer_finishes_the_file_when_its_reports_have_no_reader(tmp_path: Path) -> None:
    """Found: a writer whose parent had died crashed on its next report (EPIPE on stdout) before it
    wrote the footer. Here the report pipe's reading end is closed while frames are still coming."""
    path = tmp_path / "no-reader.mcap"
    log = FlightLog(path, batch_records=100)
    log.start()
    assert log._proc is not None and log._proc.stdout is not None
    log._proc.stdout.close()  # as if this process had died: nobody reads the writer's reports
    log._report_fd = -1
    for k in range(5_000):
        log.write_gyro(k * 0.004, (float(k), 0.0, 0.0))
    log.stop(timeout_s=20.0)
    xs, truncated = _gyro_xs(path)
    assert not truncated and xs == [float(k) for k in range(5_000)]


def test_a_writer_slow_to_finish_is_left_to_finish_and_the_log_not_called_whole(tmp_path: Path) -> None:
    """A soak on a loaded machine: the writer, given 5 s to finish an 80 MB log, was killed, the file left
    without its end, and the summary said "complete". Now stop() waits `finish_s`, then leaves the
    writer to finish on its own, and says the log is not known whole (ETIMEDOUT); the file then is."""
    path = tmp_path / "slow.mcap"
    log = FlightLog(path)
    log.start()
    for k in range(3000):
        log.write_gyro(k * 0.004, (0.1, 0.2, 0.3))
    assert log._proc is not None
    pid = log._proc.pid
    os.kill(pid, signal.SIGSTOP)  # busy elsewhere: it finishes nothing until it runs again
    try:
        log.stop(finish_s=0.5)
        s = log.stats.summary()
        assert s["complete"] is False and s["write_error"] == "ETIMEDOUT"
    finally:
        os.kill(pid, signal.SIGCONT)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(")")[1].split()[0] == "Z":
                    break
        except (ProcessLookupError, FileNotFoundError):
            break
        time.sleep(0.05)
    got = read_log(path)
    assert not got.truncated and len(got.topic("raw/gyro")) == 3000


def test_a_writer_that_died_before_finishing_is_counted(tmp_path: Path) -> None:
    path = tmp_path / "died.mcap"
    log = FlightLog(path)
    log.start()
    for k in range(200):
        log.write_gyro(k * 0.004, (0.1, 0.2, 0.3))
    assert log._proc is not None
    os.kill(log._proc.pid, signal.SIGKILL)
    log.stop()
    s = log.stats.summary()
    assert s["complete"] is False and s["write_error"] == "WRITER_DIED"
