"""The MCAP flight log: round trip of every topic, and a log cut by SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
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


_WRITER = textwrap.dedent(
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
            print(log.stats.flushed, flush=True)
            time.sleep(0.005)
    """
)


def test_log_of_a_sigkilled_writer_reads_up_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    flushed = 0
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            flushed = int(line)
            if flushed >= 2000:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert flushed >= 2000, "writer never flushed"
    contents = read_log(path)
    assert contents.truncated  # no summary, no footer
    xs = [m.data["w_body_rad_s"][0] for m in contents.messages]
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
