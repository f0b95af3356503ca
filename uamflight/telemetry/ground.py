"""Ground-station client: subscribe to one vehicle's topics into a latest-value store, send commands.

Samples arrive on Zenoh's callback thread and are parsed into their models and written into `LatestStore`
under a lock; readers (the monitor's render loop, tests) take a consistent `snapshot()`. Commands are a
blocking `get` with a timeout: from asyncio code call them through `asyncio.to_thread`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from uamflight.telemetry.messages import TOPICS, CommandReply, CommandRequest, ContactMsg, LogMsg, Msg
from uamflight.telemetry.session import TelemetryError, open_session, sign_command, zenoh_config

# Samples of tau_hat kept for the monitor's sparkline (~3 s at 100 Hz).
_HISTORY = 300


class GroundStationConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    connect: tuple[str, ...] = Field(default=("tcp/127.0.0.1:7447",), max_length=8)
    listen: tuple[str, ...] = Field(default=(), max_length=8)
    multicast_scouting: bool = False
    connect_timeout_s: float = Field(default=2.0, gt=0.0, le=60.0)
    user: str | None = Field(default=None, description="Zenoh usrpwd user")
    password: str | None = Field(default=None, description="Zenoh usrpwd password")
    ground_station_id: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    token: str | None = Field(default=None, min_length=16, description="shared command token")


@dataclass
class StoreSnapshot:
    latest: dict[str, Msg]
    counts: dict[str, int]
    tau_history: list[tuple[float, float, float, float]]  # (t_s, x, y, z)
    contacts: list[ContactMsg]
    logs: list[LogMsg]
    alive: bool | None  # None: no liveliness information yet
    bad_messages: int


@dataclass
class LatestStore:
    """Latest message per topic plus short histories; written from the Zenoh thread."""

    latest: dict[str, Msg] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(TOPICS, 0))
    tau_history: deque[tuple[float, float, float, float]] = field(
        default_factory=lambda: deque(maxlen=_HISTORY)
    )
    contacts: deque[ContactMsg] = field(default_factory=lambda: deque(maxlen=20))
    logs: deque[LogMsg] = field(default_factory=lambda: deque(maxlen=50))
    alive: bool | None = None
    bad_messages: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def put(self, topic: str, msg: Msg) -> None:
        with self._lock:
            self.latest[topic] = msg
            self.counts[topic] = self.counts.get(topic, 0) + 1
            if topic == "observer":
                tau = msg.tau_body_nm  # type: ignore[attr-defined]
                self.tau_history.append((msg.t_s, tau[0], tau[1], tau[2]))
            elif isinstance(msg, ContactMsg):
                self.contacts.append(msg)
            elif isinstance(msg, LogMsg):
                self.logs.append(msg)

    def set_alive(self, alive: bool) -> None:
        with self._lock:
            self.alive = alive

    def bad(self) -> None:
        with self._lock:
            self.bad_messages += 1

    def snapshot(self) -> StoreSnapshot:
        with self._lock:
            return StoreSnapshot(
                latest=dict(self.latest),
                counts=dict(self.counts),
                tau_history=list(self.tau_history),
                contacts=list(self.contacts),
                logs=list(self.logs),
                alive=self.alive,
                bad_messages=self.bad_messages,
            )


class GroundStation:
    """One vehicle, seen from the ground. `open()` raises `TelemetryError` if no peer answers."""

    def __init__(
        self,
        vehicle_id: str,
        cfg: GroundStationConfig,
        *,
        on_message: Callable[[str, Msg], object] | None = None,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.prefix = f"uam/{vehicle_id}"
        self.cfg = cfg
        self.store = LatestStore()
        self._on_message = on_message
        self._session: zenoh.Session | None = None
        self._decls: list[Any] = []

    def open(self) -> GroundStation:
        c = self.cfg
        zcfg = zenoh_config(
            listen=c.listen,
            connect=c.connect,
            multicast_scouting=c.multicast_scouting,
            user=c.user,
            password=c.password,
            connect_timeout_s=c.connect_timeout_s,
        )
        self._session = open_session(zcfg, c.connect, c.connect_timeout_s)
        s = self._session
        self._decls.append(s.declare_subscriber(f"{self.prefix}/*", self._on_sample))
        self._decls.append(
            s.liveliness().declare_subscriber(f"{self.prefix}/alive", self._on_alive, history=True)
        )
        return self

    def close(self) -> None:
        session, self._session = self._session, None
        if session is None:
            return
        for d in self._decls:
            with contextlib.suppress(Exception):
                d.undeclare()
        self._decls.clear()
        session.close()  # type: ignore[no-untyped-call]

    def __enter__(self) -> GroundStation:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        topic = str(sample.key_expr).rsplit("/", 1)[-1]
        model = TOPICS.get(topic)
        if model is None:
            return
        try:
            msg = model.model_validate_json(sample.payload.to_bytes())
        except ValidationError:
            self.store.bad()
            return
        self.store.put(topic, msg)
        if self._on_message is not None:
            self._on_message(topic, msg)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self.store.set_alive(sample.kind == zenoh.SampleKind.PUT)

    def command(
        self, name: str, request: CommandRequest | None = None, timeout_s: float = 2.0
    ) -> CommandReply:
        """Send `uam/<id>/cmd/<name>`; the vehicle's reply (possibly a refusal). Raises `TelemetryError`
        when nothing answers within `timeout_s`."""
        if self._session is None:
            raise TelemetryError("ground station is not open")
        payload = (request or CommandRequest()).model_dump_json().encode()
        attachment = None
        if self.cfg.ground_station_id is not None and self.cfg.token is not None:
            attachment = sign_command(self.cfg.ground_station_id, self.cfg.token.encode(), name, payload)
        replies = self._session.get(
            f"{self.prefix}/cmd/{name}", payload=payload, attachment=attachment, timeout=timeout_s
        )
        for rep in replies:
            if rep.ok is not None:
                try:
                    return CommandReply.model_validate_json(rep.ok.payload.to_bytes())
                except ValidationError as exc:
                    raise TelemetryError(f"malformed reply to {name!r}: {exc}") from exc
            if rep.err is not None:
                return CommandReply(ok=False, command=name, message=rep.err.payload.to_string())
        raise TelemetryError(f"no reply to {name!r} from vehicle {self.vehicle_id!r} within {timeout_s} s")

    def wait_for(self, predicate: Callable[[StoreSnapshot], bool], timeout_s: float) -> bool:
        """Poll the store until `predicate(snapshot)` holds (tests, scripts); False on timeout.

        Wall time on purpose: the ground station is another process on the real network; it never runs
        on the vehicle's (sim) clock."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self.store.snapshot()):
                return True
            time.sleep(0.01)
        return predicate(self.store.snapshot())
