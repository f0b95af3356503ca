"""The vehicle's telemetry publisher: topics under `uam/<vehicle_id>/`, a liveliness token, commands.

The control path calls `publish(topic, msg)`, which does only a rate check on the message's own `t_s` and a
bounded hand-off: an append to that topic's deque (drop-oldest, drops counted) under a lock that the worker
holds only for a `popleft`. JSON encoding and the Zenoh put happen on one dedicated daemon thread. A thread
rather than an asyncio task + `to_thread`: a put is a blocking FFI call (BLOCK congestion control on the
events can wait for the network), `to_thread` would still cost the loop a Future and a callback per
message, and a thread keeps publishing when the loop is busy or when the publisher is used from sync code
(the bench, the log replayer).

Commands arrive on Zenoh's own thread and go to the `CommandDesk` (`commands.py`): checked there, an
authorized one runs on the loop thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import zenoh

from uamflight.config.app import TelemetryConfig
from uamflight.osthread import name_this_thread
from uamflight.telemetry.commands import Command, CommandDesk, CommandHandler
from uamflight.telemetry.ground import GroundStation, GroundStationConfig
from uamflight.telemetry.messages import (
    EVENT_TOPICS,
    TOPICS,
    HealthMsg,
    LogLevel,
    LogMsg,
    Msg,
)
from uamflight.telemetry.session import (
    CommandAuth,
    TelemetryError,
    open_session,
    read_ground_stations,
    read_secret,
    zenoh_config,
)

# GroundStation and TelemetryError are re-exported: this module is the one import for both ends.
__all__ = [
    "Command",
    "GroundStation",
    "GroundStationConfig",
    "TelemetryError",
    "TelemetryPublisher",
    "TelemetryStats",
]

logger = logging.getLogger(__name__)
_VEHICLE_ID = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
# A sample at most this fraction of a period early still counts as on time (source jitter).
_RATE_TOLERANCE = 0.1
# Worker wake-up when idle [s]; only bounds how fast stop() is noticed, not latency (publish wakes it).
_IDLE_WAIT_S = 0.1


@dataclass
class TelemetryStats:
    queued: dict[str, int] = field(default_factory=dict)
    published: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)  # evicted from a full hand-off queue
    rate_limited: dict[str, int] = field(default_factory=dict)
    send_errors: int = 0
    commands_refused: int = 0
    commands_handled: int = 0
    commands_dropped: int = 0  # a query that broke the handler itself: no reply (the ground side times out)


class TelemetryPublisher:
    """`publish()` from the control path; everything else on the worker or Zenoh's threads.

    Use as `with TelemetryPublisher(...) as tp:` / `async with` (which binds the running loop for the
    command handlers), or `start()` / `stop()`.
    """

    def __init__(
        self, vehicle_id: str, cfg: TelemetryConfig, *, loop: asyncio.AbstractEventLoop | None = None
    ) -> None:
        if not _VEHICLE_ID.match(vehicle_id):
            raise ValueError(f"vehicle id {vehicle_id!r} is not a valid key chunk")
        self.vehicle_id = vehicle_id
        self.prefix = f"uam/{vehicle_id}"
        self._cfg = cfg
        self._loop = loop
        rates = cfg.rates_hz
        self._period = {t: 0.0 for t in TOPICS}
        self._period.update(
            observer=1.0 / rates.observer,
            state=1.0 / rates.state,
            arms=1.0 / rates.arms,
            health=1.0 / rates.health,
        )
        self._next_due = {t: -float("inf") for t in TOPICS}
        self._last_t = {t: -float("inf") for t in TOPICS}
        self._queues: dict[str, deque[Msg]] = {t: deque(maxlen=cfg.queue_depth) for t in TOPICS}
        self._event_queues = [(t, q) for t, q in self._queues.items() if t in EVENT_TOPICS]
        self._stream_queues = [(t, q) for t, q in self._queues.items() if t not in EVENT_TOPICS]
        self.stats = TelemetryStats(
            queued=dict.fromkeys(TOPICS, 0),
            published=dict.fromkeys(TOPICS, 0),
            dropped=dict.fromkeys(TOPICS, 0),
            rate_limited=dict.fromkeys(TOPICS, 0),
        )
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._latest_t_s = 0.0
        self._session: zenoh.Session | None = None
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._decls: list[Any] = []
        self._desk = CommandDesk(
            CommandAuth(read_ground_stations(cfg.ground_stations_file) if cfg.ground_stations_file else {}),
            self.stats,
            lambda: self._loop,
            lambda level, text: self.log(self._latest_t_s, level, text),
            cfg.command_timeout_s,
            lambda: self._latest_t_s,
        )

    # --- lifecycle -----------------------------------------------------------------------------------

    def start(self) -> None:
        if self._session is not None:
            return
        if self._loop is None:
            with contextlib.suppress(RuntimeError):
                self._loop = asyncio.get_running_loop()
        c = self._cfg
        password = read_secret(c.password_file) if c.password_file else None
        zcfg = zenoh_config(
            listen=c.listen,
            connect=c.connect,
            multicast_scouting=c.multicast_scouting,
            user=c.user,
            password=password,
            dictionary_file=c.usrpwd_dictionary_file,
            connect_timeout_s=c.connect_timeout_s,
        )
        session = open_session(zcfg, c.connect, c.connect_timeout_s)
        self._session = session
        try:
            json_enc = zenoh.Encoding.APPLICATION_JSON
            for topic in TOPICS:
                if topic == "observer":  # the torque stream: latest wins, no batching delay
                    qos: dict[str, Any] = dict(
                        congestion_control=zenoh.CongestionControl.DROP,
                        priority=zenoh.Priority.DATA_HIGH,
                        express=True,
                    )
                elif topic in EVENT_TOPICS:  # events must arrive; blocking only ever stalls the worker
                    qos = dict(
                        congestion_control=zenoh.CongestionControl.BLOCK,
                        priority=zenoh.Priority.INTERACTIVE_HIGH,
                        express=True,
                    )
                else:
                    qos = dict(congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.DATA)
                self._pubs[topic] = session.declare_publisher(
                    f"{self.prefix}/{topic}", encoding=json_enc, **qos
                )
            self._decls.append(session.liveliness().declare_token(f"{self.prefix}/alive"))
            self._decls.append(session.declare_queryable(f"{self.prefix}/cmd/*", self._on_query))
        except Exception:
            session.close()  # type: ignore[no-untyped-call]
            self._session = None
            raise
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name=f"telemetry[{self.vehicle_id}]", daemon=True)
        self._thread.start()

    def stop(self, drain_timeout_s: float = 1.0) -> None:
        """Send what is queued (bounded by `drain_timeout_s`), then close the session."""
        thread = self._thread
        if thread is not None:
            self._stopping.set()
            self._wake.set()
            thread.join(drain_timeout_s)
            self._thread = None
        self._desk.cancel()
        session, self._session = self._session, None
        if session is not None:
            for d in self._decls:
                with contextlib.suppress(Exception):
                    d.undeclare()
            self._decls.clear()
            self._pubs.clear()
            session.close()  # type: ignore[no-untyped-call]

    def __enter__(self) -> TelemetryPublisher:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    async def __aenter__(self) -> TelemetryPublisher:
        self._loop = asyncio.get_running_loop()
        await asyncio.to_thread(self.start)  # opening waits for peers: keep it off the loop
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.gather(*self._desk.cancel(), return_exceptions=True)
        await asyncio.to_thread(self.stop)

    # --- the control path ------------------------------------------------------------------------------

    def publish(self, topic: str, msg: Msg) -> bool:
        """Queue `msg` for `uam/<id>/<topic>`; False when rate-limited. Never blocks, never does I/O.

        The rate limit runs on `msg.t_s` (vehicle clock): one message per period slot, a sample up to 10 %
        of a period early still on time; time going backwards (a new sim run) restarts the slots.
        """
        t = msg.t_s
        self._latest_t_s = t
        period = self._period[topic]
        if period > 0.0:
            due = self._next_due[topic]
            if t < self._last_t[topic]:
                due = t  # clock restarted
            elif t < due - _RATE_TOLERANCE * period:
                self.stats.rate_limited[topic] += 1
                return False
            nxt = due + period
            self._next_due[topic] = nxt if nxt > t else t + period
            self._last_t[topic] = t
        q = self._queues[topic]
        with self._lock:
            if len(q) == q.maxlen:
                self.stats.dropped[topic] += 1
            q.append(msg)
            self.stats.queued[topic] += 1
        if not self._wake.is_set():
            self._wake.set()
        return True

    def log(self, t_s: float, level: LogLevel, text: str) -> bool:
        return self.publish("log", LogMsg.model_construct(t_s=t_s, level=level, text=text[:2000]))

    def health(
        self,
        t_s: float,
        links_ok: dict[str, bool] | None = None,
        gyro_rate_hz: float | None = None,
        log_drops: int = 0,
    ) -> HealthMsg:
        """A HealthMsg with this publisher's drop and refusal counters filled in (publish it as "health")."""
        return HealthMsg.model_construct(
            t_s=t_s,
            links_ok=dict(links_ok or {}),
            gyro_rate_hz=gyro_rate_hz,
            drops={k: v for k, v in self.stats.dropped.items() if v},
            commands_refused=self.stats.commands_refused,
            log_drops=log_drops,
        )

    def on_command(self, name: str, handler: CommandHandler) -> None:
        """Register the handler of `uam/<id>/cmd/<name>`; it runs on the asyncio loop thread and returns a
        CommandReply (or None for a plain ok), directly or as an awaitable. Keep it quick (set a flag)."""
        self._desk.on_command(name, handler)

    def has_subscribers(self, topic: str) -> bool:
        """Whether any subscriber matches `uam/<id>/<topic>` now (Zenoh matching status)."""
        pub = self._pubs.get(topic)
        if pub is None:
            return False
        status = pub.matching_status  # the stub says bool; 1.10.2 returns a MatchingStatus
        return bool(getattr(status, "matching", status))

    # --- worker thread ---------------------------------------------------------------------------------

    def _pop(self) -> tuple[str, Msg] | None:
        """Events first; then the stream whose oldest message is oldest (vehicle time).

        A fixed topic order among the streams starved the later ones behind a backlog: faster than real
        time the state queue never emptied, and the observer stream reached the ground 38 sim seconds
        late or not at all."""
        with self._lock:
            for topic, q in self._event_queues:
                if q:
                    return topic, q.popleft()
            best: tuple[str, deque[Msg]] | None = None
            best_t = float("inf")
            for topic, q in self._stream_queues:
                if q and q[0].t_s < best_t:
                    best, best_t = (topic, q), q[0].t_s
            if best is None:
                return None
            return best[0], best[1].popleft()

    def _send(self, topic: str, data: bytes) -> None:
        self._pubs[topic].put(data)

    def _run(self) -> None:
        name_this_thread("uam-telemetry")
        while True:
            self._wake.wait(_IDLE_WAIT_S)
            self._wake.clear()
            while (item := self._pop()) is not None:
                topic, msg = item
                try:
                    self._send(topic, msg.model_dump_json().encode())
                    self.stats.published[topic] += 1
                except Exception:  # a bad message or a closed session must not kill the worker
                    self.stats.send_errors += 1
                    logger.exception("telemetry: publishing %s failed", topic)
            if self._stopping.is_set():
                return

    # --- commands (Zenoh thread) -----------------------------------------------------------------------

    def _on_query(self, query: zenoh.Query) -> None:
        name = str(query.key_expr).rsplit("/", 1)[-1]
        payload = query.payload.to_bytes() if query.payload is not None else b""
        attachment = query.attachment.to_bytes() if query.attachment is not None else None
        try:
            reply = self._desk.handle(name, payload, attachment)
        except Exception:  # a bug on this thread must not take the queryable down: drop, count, log
            self.stats.commands_dropped += 1
            logger.exception("telemetry: command query %r dropped", name[:64])
            query.drop()  # type: ignore[no-untyped-call]
            return
        try:
            query.reply(query.key_expr, reply.model_dump_json(), encoding=zenoh.Encoding.APPLICATION_JSON)
        finally:
            query.drop()  # type: ignore[no-untyped-call]
