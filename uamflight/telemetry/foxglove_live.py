"""Live Foxglove view: the telemetry messages and the 3-D scene on a Foxglove WebSocket server.

A ground-side piece (`uamflight monitor --foxglove`, `uamflight sim --foxglove`): the drone never runs it.
`write()` is a bounded hand-off like the flight log's; a worker thread builds the scene
(uamflight.telemetry.scene, the very messages the log holds) and logs everything at the flight's own
time, which the server also broadcasts (the `time` capability) so the app's clock follows the flight.
Needs `foxglove-sdk` (the `foxglove` extra, installed with the simulator).
"""

from __future__ import annotations

import json
import logging
import threading
from collections import deque
from typing import TYPE_CHECKING, Any

from uamflight.errors import UamError
from uamflight.osthread import name_this_thread
from uamflight.telemetry.foxglove_schemas import SCHEMAS
from uamflight.telemetry.messages import TOPICS, Msg, StateMsg
from uamflight.telemetry.scene import SCENE_TOPICS, SceneBuilder, TrueRoof

if TYPE_CHECKING:
    from uamflight.config.vehicle import VehicleConfig

logger = logging.getLogger(__name__)
_IDLE_WAIT_S = 0.2
DEFAULT_PORT = 8765  # the Foxglove app's default for a WebSocket connection


def add_foxglove_options(parser: Any, what: str) -> None:
    """`--foxglove [PORT]` and `--foxglove-host` of the commands that serve this view (monitor, sim)."""
    parser.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"serve {what} to the Foxglove app (WebSocket, default port {DEFAULT_PORT}; 0: any free port)",
    )
    parser.add_argument("--foxglove-host", default="127.0.0.1", help="--foxglove: the address to listen on")


class FoxgloveUnavailable(UamError):
    """foxglove-sdk is not installed, or the server could not start (the port taken)."""


class FoxgloveLive:
    """`with FoxgloveLive(vehicle, port=8765) as live: live.write("state", msg)`; `port=0` picks one."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        true_roof: TrueRoof | None = None,
        queue_depth: int = 8192,
    ) -> None:
        self._scene = SceneBuilder(vehicle, true_roof=true_roof)
        self._host, self._port = host, port
        self._queue: deque[tuple[str, Msg]] = deque(maxlen=queue_depth)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._server: Any = None
        self._context: Any = None
        self._channels: dict[str, Any] = {}
        self.dropped = 0
        self.sent = 0
        self.errors = 0

    @property
    def port(self) -> int:
        return int(self._server.port) if self._server is not None else self._port

    def start(self) -> FoxgloveLive:
        try:
            import foxglove
            from foxglove.websocket import Capability
        except ImportError as exc:
            raise FoxgloveUnavailable(
                "the live Foxglove view needs foxglove-sdk: pip install 'uamflight[foxglove]'"
            ) from exc
        # One context per view (the SDK's global one would mix runs); it must outlive its channels.
        self._context = context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name="uamflight",
                host=self._host,
                port=self._port,
                capabilities=[Capability.Time],
                context=context,
            )
        except Exception as exc:  # the SDK raises its own error types for a taken port
            raise FoxgloveUnavailable(f"cannot serve Foxglove on {self._host}:{self._port}: {exc}") from exc
        schemas = {t: (m.__name__, m.model_json_schema()) for t, m in TOPICS.items()}
        schemas.update({t: (name, SCHEMAS[name]) for t, name in SCENE_TOPICS.items()})
        for topic, (name, body) in schemas.items():
            schema = foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())
            self._channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding="json", context=context
            )
        self._thread = threading.Thread(target=self._run, name="foxglove-live", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stopping.set()
            self._wake.set()
            thread.join(timeout_s)
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> FoxgloveLive:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def write(self, topic: str, msg: Msg) -> bool:
        """Queue one telemetry message; never blocks (a full queue drops its oldest)."""
        with self._lock:
            full = len(self._queue) == self._queue.maxlen
            if full:
                self.dropped += 1
            self._queue.append((topic, msg))
        self._wake.set()
        return not full

    def _take_all(self) -> deque[tuple[str, Msg]]:
        with self._lock:
            batch, self._queue = self._queue, deque(maxlen=self._queue.maxlen)
        return batch

    def _run(self) -> None:
        name_this_thread("uam-foxglove")
        while True:
            self._wake.wait(_IDLE_WAIT_S)
            self._wake.clear()
            stopping = self._stopping.is_set()
            for topic, msg in self._take_all():
                try:
                    self._send(topic, msg)
                except Exception:  # one bad message must not end the view
                    self.errors += 1
                    logger.exception("foxglove live: %s dropped", topic)
            if stopping:
                return

    def _send(self, topic: str, msg: Msg) -> None:
        t_ns = max(0, round(msg.t_s * 1e9))
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(msg.model_dump_json(), log_time=t_ns)
            self.sent += 1
        for s_topic, s_t, data in self._scene.feed(topic, msg):
            self._channels[s_topic].log(json.dumps(data), log_time=max(0, round(s_t * 1e9)))
            self.sent += 1
        if isinstance(msg, StateMsg) and self._server is not None:
            self._server.broadcast_time(t_ns)
