"""TelemetryPublisher <-> GroundStation over real Zenoh sessions on loopback."""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time

import pytest

from uamflight.telemetry.messages import (
    ArmsMsg,
    CommandReply,
    CommandRequest,
    ContactMsg,
    HealthMsg,
    JointsMsg,
    LandingMsg,
    LogMsg,
    Msg,
    ObserverMsg,
    StateMsg,
    SurfaceMsg,
)
from uamflight.telemetry.session import CommandAuth, sign_command
from uamflight.telemetry.zenoh import Command, GroundStation, TelemetryError, TelemetryPublisher

from .conftest import GS_ID, GS_TOKEN, Loopback

J = JointsMsg(
    q_rad=(1.0, 0.0, 1.6),
    qdot_rad_s=(0, 0, 0),
    current_a=(0, 0, 0),
    temperature_c=(30, 30, 30),
    fault_flags=(0, 0, 0),
)


def _stream(topic: str, t: float) -> Msg:
    if topic == "observer":
        return ObserverMsg(t_s=t, tau_body_nm=(0.1, -0.2, 0.3), threshold_nm=0.4, armed=True)
    if topic == "state":
        return StateMsg(
            t_s=t,
            phase="probe",
            pos_ned_m=(1, 0, -1.5),
            vel_ned_m_s=(0, 0, 0),
            q_wxyz=(1, 0, 0, 0),
            armed=True,
            landed=False,
            mode="offboard",
            battery_v=24.8,
            battery_remaining=0.8,
        )
    if topic == "arms":
        return ArmsMsg(t_s=t, right=J, left=J)
    return HealthMsg(t_s=t, links_ok={"flight": True, "arms": True}, gyro_rate_hz=250.0)


def _event(topic: str, t: float) -> Msg:
    if topic == "contact":
        return ContactMsg(
            t_s=t, arm="right", point_world_m=(1, 0.3, -0.4), tau_body_nm=(0.5, 0, 0), angle_deg=12.0
        )
    if topic == "surface":
        return SurfaceMsg(
            t_s=t,
            normal_ned=(0.2, 0, -0.98),
            centroid_ned_m=(1, 0, -0.4),
            incline_deg=11.5,
            heading_deg=0.0,
            residual_m=0.001,
            n_points=2,
        )
    if topic == "landing":
        return LandingMsg(
            t_s=t,
            approach_ned_m=(1, 0, -1.4),
            touchdown_ned_m=(1, 0, -0.5),
            yaw_deg=0.0,
            incline_deg=11.5,
            ee_right_body_m=(0.18, 0.45, 0.2),
            ee_left_body_m=(0.18, -0.45, 0.2),
        )
    return LogMsg(t_s=t, level="info", text=f"event at {t}")


async def test_every_topic_arrives_at_its_configured_rate(loopback: Loopback) -> None:
    async with TelemetryPublisher("v1", loopback.vehicle) as tp:
        with GroundStation("v1", loopback.ground()) as gs:
            assert gs.wait_for(lambda s: s.alive is True, 3.0), "liveliness token not seen"
            # The subscription reaches the vehicle a moment after the session opens; puts before it are lost.
            assert await asyncio.to_thread(gs.wait_for, lambda s: tp.has_subscribers("observer"), 3.0)
            # 2 s of sim time at 400 Hz: faster than every stream's limit.
            dt, n = 0.0025, 800
            for k in range(n):
                t = k * dt
                for topic in ("observer", "state", "arms", "health"):
                    tp.publish(topic, _stream(topic, t))
                if k % 160 == 0:  # five of each event, never rate-limited
                    for topic in ("contact", "surface", "landing", "log"):
                        assert tp.publish(topic, _event(topic, t))
                if k % 4 == 0:
                    # Paced like the real 100 Hz stream: the torque stream is express + DROP, so a burst
                    # that outruns the link is dropped by Zenoh (by design: the latest value wins).
                    await asyncio.sleep(0.002)
            rates = loopback.vehicle.rates_hz
            streams = ("observer", "state", "arms", "health")
            expected = {
                "observer": round(n * dt * rates.observer),
                "state": round(n * dt * rates.state),
                "arms": round(n * dt * rates.arms),
                "health": round(n * dt * rates.health),
                "contact": 5,
                "surface": 5,
                "landing": 5,
                "log": 5,
            }
            # The sending side is exact: the rate limit runs on the messages' sim time, not the wall clock.
            # A slot's sample may come up to 10 % early, so a window holds at most one extra (fence post).
            for topic, c in expected.items():
                q = tp.stats.queued[topic]
                assert c <= q <= (c + 1 if topic in streams else c), (topic, tp.stats.queued)
                assert tp.stats.rate_limited[topic] == (n - q if topic in streams else 0), (
                    tp.stats.rate_limited
                )
            assert sum(tp.stats.dropped.values()) == 0

            # The receiving side: events are BLOCK (reliable), so all of them. The streams are DROP: a put
            # that finds Zenoh's queue full is discarded (by design: the latest value wins), which on this
            # loopback happens only when a loaded machine stalls the worker or the subscriber. None was
            # lost in 10 runs here; 5 % is the stated tolerance for a stall, while a broken rate limit or a
            # lost subscription fails the exact sending-side counts above or loses far more than 5 %.
            def enough(got: dict[str, int]) -> bool:
                return all(got[t] >= (0.95 * c if t in streams else c) for t, c in expected.items())

            ok = await asyncio.to_thread(gs.wait_for, lambda s: enough(s.counts), 5.0)
            await asyncio.sleep(0.2)  # anything extra would arrive now
            counts = gs.store.snapshot().counts
            assert ok, counts
            for topic, c in expected.items():
                sent = tp.stats.queued[topic]
                low = 0.95 * c if topic in streams else c
                assert low <= counts[topic] <= sent, (topic, counts, tp.stats.queued)
            latest = gs.store.snapshot().latest
            assert latest["state"] == _stream("state", latest["state"].t_s)
            assert isinstance(latest["landing"], LandingMsg)


async def test_liveliness_goes_away_when_the_vehicle_stops(loopback: Loopback) -> None:
    tp = TelemetryPublisher("v2", loopback.vehicle)
    await asyncio.to_thread(tp.start)
    with GroundStation("v2", loopback.ground()) as gs:
        assert gs.wait_for(lambda s: s.alive is True, 3.0)
        await asyncio.to_thread(tp.stop)
        assert await asyncio.to_thread(gs.wait_for, lambda s: s.alive is False, 3.0)


async def test_authorized_command_reaches_the_handler_unauthorized_is_refused_and_logged(
    loopback: Loopback,
) -> None:
    received: list[Command] = []
    loop_threads: list[int] = []

    def on_abort(cmd: Command) -> CommandReply:
        received.append(cmd)
        loop_threads.append(threading.get_ident())
        return CommandReply(ok=True, command=cmd.name, message="aborting")

    async def on_status(cmd: Command) -> CommandReply:
        await asyncio.sleep(0.01)
        return CommandReply(ok=True, command=cmd.name, data={"phase": "probe"})

    async with TelemetryPublisher("v3", loopback.vehicle) as tp:
        tp.on_command("abort", on_abort)
        tp.on_command("status", on_status)
        with (
            GroundStation("v3", loopback.ground()) as good,
            GroundStation("v3", loopback.ground(token="x" * 24)) as wrong_token,
            GroundStation("v3", loopback.ground(ground_station_id=None, token=None)) as anonymous,
        ):
            rep = await asyncio.to_thread(good.command, "abort", CommandRequest(reason="test"))
            assert rep.ok and not rep.refused and rep.message == "aborting"
            assert len(received) == 1 and received[0].ground_station_id == GS_ID
            assert received[0].request.reason == "test"
            assert loop_threads == [threading.get_ident()], "handler must run on the loop thread"
            rep = await asyncio.to_thread(good.command, "status")
            assert rep.ok and rep.data == {"phase": "probe"}

            for gs in (wrong_token, anonymous):
                rep = await asyncio.to_thread(gs.command, "abort")
                assert not rep.ok and rep.refused and "refused" in rep.message
            assert len(received) == 1, "a refused command must not reach the handler"
            assert tp.stats.commands_refused == 2
            assert await asyncio.to_thread(
                good.wait_for, lambda s: sum("refused" in m.text for m in s.logs) == 2, 3.0
            ), good.store.snapshot().logs
            rep = await asyncio.to_thread(good.command, "land_now")
            assert not rep.ok and "unknown command" in rep.message


async def test_handler_that_does_not_answer_times_out(loopback: Loopback) -> None:
    cfg = loopback.vehicle.model_copy(update={"command_timeout_s": 0.2})
    never = asyncio.Event()

    async def stuck(cmd: Command) -> CommandReply:
        await never.wait()
        raise AssertionError("unreachable")

    async with TelemetryPublisher("v4", cfg) as tp:
        tp.on_command("confirm", stuck)
        with GroundStation("v4", loopback.ground()) as gs:
            rep = await asyncio.to_thread(gs.command, "confirm")
            assert not rep.ok and "in time" in rep.message


def test_wrong_zenoh_password_is_a_clear_error(loopback: Loopback) -> None:
    users = loopback.tmp / "zenoh_users.txt"
    users.write_text("gs1:right-password\n")
    cfg = loopback.vehicle.model_copy(update={"usrpwd_dictionary_file": str(users)})
    with TelemetryPublisher("v5", cfg):
        with GroundStation("v5", loopback.ground(user="gs1", password="right-password")) as gs:
            assert gs.wait_for(lambda s: s.alive is True, 3.0)
        bad = GroundStation("v5", loopback.ground(user="gs1", password="wrong", connect_timeout_s=0.5))
        with pytest.raises(TelemetryError, match="user/password was refused"):
            bad.open()


def test_publish_never_blocks_with_the_worker_stalled(loopback: Loopback) -> None:
    cfg = loopback.vehicle.model_copy(update={"queue_depth": 64})
    tp = TelemetryPublisher("v6", cfg)
    tp.start()
    release = threading.Event()
    entered = threading.Event()
    sent: list[str] = []

    def stalled_send(topic: str, data: bytes) -> None:
        entered.set()
        release.wait(10.0)  # the network (or a BLOCK put) hangs
        sent.append(topic)

    tp._send = stalled_send  # type: ignore[method-assign]
    try:
        tp.publish("contact", _event("contact", 0.0))
        assert entered.wait(2.0)
        # Publishing must finish while the worker is stuck: if publish() waited on the worker, this
        # thread would hang until `release` (10 s). The per-call cost is the bench's job, not a test's.
        n = 5000
        done = threading.Event()

        def burst() -> None:
            for k in range(n):
                tp.publish("log", _event("log", k * 1e-3))
            done.set()

        threading.Thread(target=burst, daemon=True).start()
        assert done.wait(5.0), "publish() blocked behind a stalled worker"
        assert not release.is_set() and sent == []  # the worker really was stuck the whole time
        assert tp.stats.dropped["log"] == n - 64
        assert tp.stats.queued["log"] == n
    finally:
        release.set()
        tp.stop()
    assert sent.count("log") == 64  # the newest 64 were kept and sent once the worker ran again


def test_a_backlog_drains_events_first_then_every_stream_in_time_order(loopback: Loopback) -> None:
    """Behind a stalled worker (a faster-than-real-time sim, a busy companion computer) no stream may
    starve another: a fixed topic order sent the whole state backlog before the first observer sample."""
    tp = TelemetryPublisher("v8", loopback.vehicle.model_copy(update={"queue_depth": 4096}))
    tp.start()
    release = threading.Event()
    entered = threading.Event()
    sent: list[tuple[str, float]] = []

    def stalled_send(topic: str, data: bytes) -> None:
        entered.set()
        release.wait(10.0)
        sent.append((topic, json.loads(data)["t_s"]))

    tp._send = stalled_send  # type: ignore[method-assign]
    try:
        tp.publish("log", _event("log", 0.0))
        assert entered.wait(2.0)
        for k in range(1, 201):  # 2 s of vehicle time at 100 Hz: every stream at its configured rate
            t = k * 0.01
            for topic in ("state", "observer", "arms", "health"):
                tp.publish(topic, _stream(topic, t))
            if k == 150:
                tp.publish("contact", _event("contact", t))
        queued = sum(tp.stats.queued[t] for t in ("state", "observer", "arms", "health"))
        assert tp.stats.queued["observer"] > tp.stats.queued["state"] > 0
    finally:
        release.set()
        tp.stop(drain_timeout_s=10.0)
    assert sent[0] == ("log", 0.0)
    assert sent[1] == ("contact", 1.5), sent[:3]  # the event jumps the whole stream backlog
    streams = sent[2:]
    assert len(streams) == queued
    times = [t for _, t in streams]
    assert times == sorted(times), "streams left out of vehicle-time order"
    first_half = {topic for topic, t in streams[: len(streams) // 2]}
    assert first_half == {"state", "observer", "arms", "health"}


def test_rate_limit_uses_message_time_and_restarts_with_the_clock(loopback: Loopback) -> None:
    tp = TelemetryPublisher("v7", loopback.vehicle)  # not started: publish() needs no session
    accepted = [tp.publish("state", _stream("state", k * 0.01)) for k in range(100)]  # 100 Hz for 1 s
    assert sum(accepted) == 20
    assert tp.publish("state", _stream("state", 0.0)), "time went backwards: a new run starts"
    # 10 % early still counts as on time (jitter of a 20 Hz source)
    assert tp.publish("state", _stream("state", 0.046))


def test_command_auth_rejects_replayed_nonce_and_forged_mac() -> None:
    auth = CommandAuth({GS_ID: GS_TOKEN.encode()})
    payload = CommandRequest().model_dump_json().encode()
    att = sign_command(GS_ID, GS_TOKEN.encode(), "abort", payload)
    assert auth.check("abort", payload, att) == (GS_ID, "")
    assert auth.check("abort", payload, att)[1] == "replayed nonce"
    att2 = sign_command(GS_ID, GS_TOKEN.encode(), "abort", payload)
    assert auth.check("confirm", payload, att2)[1], "a MAC for abort must not authorize confirm"
    assert auth.check("abort", b'{"reason":"x"}', att2)[1], "the MAC covers the payload"
    assert auth.check("abort", payload, b"not json")[1] == "malformed credentials"
    assert auth.check("abort", payload, None)[1] == "no credentials"


def test_report_budget_lets_a_burst_through_then_one_a_second_and_counts_the_rest() -> None:
    from uamflight.telemetry.report_budget import ReportBudget

    b = ReportBudget(burst=3, per_s=1.0)
    got = [b.allow(0.0) for _ in range(10)]
    assert got[:3] == [(True, 0)] * 3 and all(g == (False, 0) for g in got[3:])
    assert b.allow(0.5) == (False, 0)  # half a token
    assert b.allow(1.0) == (True, 8)  # one token back: reported, with the 8 withheld since
    assert b.allow(1.0) == (False, 0)
    assert b.allow(100.0) == (True, 1) and b.allow(100.0) == (True, 0)  # refilled to the burst only


async def test_a_flood_of_refused_commands_is_counted_not_logged_one_by_one(
    loopback: Loopback, caplog: pytest.LogCaptureFixture
) -> None:
    """Thousands of refused commands (issue #21): every one counted and answered, but the journal and
    the telemetry's reliable event queue get a burst and then one report a second, not one each; an
    authorized command still goes through."""
    import concurrent.futures as cf

    received: list[Command] = []

    def on_abort(cmd: Command) -> CommandReply:
        received.append(cmd)
        return CommandReply(ok=True, command=cmd.name)

    async with TelemetryPublisher("v9", loopback.vehicle) as tp:
        tp.on_command("abort", on_abort)
        with (
            GroundStation("v9", loopback.ground()) as good,
            GroundStation("v9", loopback.ground(token="y" * 24)) as forger,
        ):
            n = 2000
            t0 = time.monotonic()
            with (
                caplog.at_level(logging.WARNING, logger="uamflight.telemetry.zenoh"),
                cf.ThreadPoolExecutor(4) as pool,
            ):
                replies = list(pool.map(lambda _: forger.command("abort"), range(n)))
            flood_s = time.monotonic() - t0
            assert all(r.refused and not r.ok for r in replies) and tp.stats.commands_refused == n
            reports = [r for r in caplog.records if "refused command" in r.getMessage()]
            allowed = 5 + flood_s * 1.0 + 1  # the burst, one a second, one fence post
            assert 1 <= len(reports) <= allowed, (len(reports), flood_s)
            assert tp.stats.queued["log"] == len(reports)
            assert not received
            rep = await asyncio.to_thread(good.command, "abort")
            assert rep.ok and len(received) == 1
