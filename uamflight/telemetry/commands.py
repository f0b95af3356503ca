"""The command queryable's desk: check, refuse or hand over to the loop, and wait for the reply.

Commands arrive on Zenoh's own thread. They are authenticated there (pure CPU, see `session.py`); an
authorized one is handed to the asyncio loop with `loop.call_soon_threadsafe`, the handler runs on the loop
thread, and the Zenoh thread waits (bounded by `timeout_s`) for its reply on a `concurrent.futures.Future`.
No asyncio object is touched from the Zenoh thread. Every refusal is counted; a flood of them is reported
in a burst and then once a second (`report_budget.py`).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import inspect
import logging
import re
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Protocol

from uamflight.telemetry.messages import CommandReply, CommandRequest, LogLevel
from uamflight.telemetry.report_budget import ReportBudget
from uamflight.telemetry.session import CommandAuth

logger = logging.getLogger("uamflight.telemetry.zenoh")  # one logger name for the publisher's two halves
# A command payload is {reason <= 200 chars, a few args}: far below this; bigger is refused unread.
MAX_COMMAND_PAYLOAD_BYTES = 8192
_COMMAND_NAME = re.compile(r"[a-z_]{1,32}")


@dataclass(frozen=True)
class Command:
    """What a command handler receives: the name, who sent it (authenticated) and the request."""

    name: str
    ground_station_id: str
    request: CommandRequest


CommandHandler = Callable[[Command], "CommandReply | Awaitable[CommandReply | None] | None"]


class CommandCounts(Protocol):
    """The counters the desk keeps (the publisher's TelemetryStats has them)."""

    commands_refused: int
    commands_handled: int


class CommandDesk:
    """The publisher's command side: `handle()` on Zenoh's thread, the handlers on the loop's."""

    def __init__(
        self,
        auth: CommandAuth,
        stats: CommandCounts,
        loop: Callable[[], asyncio.AbstractEventLoop | None],
        log: Callable[[LogLevel, str], object],
        timeout_s: float,
        now_s: Callable[[], float],
    ) -> None:
        """`now_s`: the vehicle's time (the publisher's latest message time, sim time in SITL), which
        paces the refusal reports."""
        self._auth = auth
        self.stats = stats
        self._loop = loop
        self._log = log
        self._now_s = now_s
        self._timeout_s = timeout_s
        self._handlers: dict[str, CommandHandler] = {}
        self._tasks: set[asyncio.Future[Any]] = set()
        self._refusals = ReportBudget()  # refusals are all counted, a burst and then 1/s reported

    def on_command(self, name: str, handler: CommandHandler) -> None:
        if not _COMMAND_NAME.fullmatch(name):
            raise ValueError(f"bad command name {name!r}")
        self._handlers[name] = handler

    def cancel(self) -> list[asyncio.Future[Any]]:
        """Cancel the handlers still running (the loop's); the cancelled tasks, to await."""
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        return tasks

    def handle(self, name: str, payload: bytes, attachment: bytes | None) -> CommandReply:
        """The reply to one query (Zenoh's thread): refused, or the handler's reply from the loop."""
        if not _COMMAND_NAME.fullmatch(name):
            self.stats.commands_refused += 1
            return CommandReply(
                ok=False, command=name[:64], refused=True, message="refused: bad command name"
            )
        if len(payload) > MAX_COMMAND_PAYLOAD_BYTES:
            self.stats.commands_refused += 1
            return CommandReply(
                ok=False,
                command=name,
                refused=True,
                message=f"refused: payload over {MAX_COMMAND_PAYLOAD_BYTES} bytes",
            )
        gs_id, why = self._auth.check(name, payload, attachment)
        if why:
            self.stats.commands_refused += 1
            # On the vehicle's clock: with none advancing (no flight), the burst is all that is reported.
            report, withheld = self._refusals.allow(self._now_s())
            if report:
                text = f"refused command {name!r} from {gs_id or 'unidentified session'}: {why}"
                if withheld:
                    text += f" ({withheld} more refused since the last report)"
                logger.warning("telemetry: %s", text)
                self._log("warning", text)
            return CommandReply(ok=False, command=name, refused=True, message=f"refused: {why}")
        assert gs_id is not None
        try:
            request = CommandRequest.model_validate_json(payload or b"{}")
        except ValueError as exc:
            return CommandReply(ok=False, command=name, message=f"bad request: {exc}")
        handler = self._handlers.get(name)
        loop = self._loop()
        if handler is None:
            return CommandReply(ok=False, command=name, message=f"unknown command {name!r}")
        if loop is None or loop.is_closed():
            return CommandReply(ok=False, command=name, message="no event loop to run the handler")
        self._log("info", f"command {name!r} from {gs_id}: {request.reason}")
        fut: concurrent.futures.Future[CommandReply] = concurrent.futures.Future()
        cmd = Command(name=name, ground_station_id=gs_id, request=request)
        try:
            loop.call_soon_threadsafe(self._dispatch, handler, cmd, fut)
            reply = fut.result(timeout=self._timeout_s)
        except RuntimeError:  # the loop closed under us
            return CommandReply(ok=False, command=name, message="event loop closed")
        except concurrent.futures.TimeoutError:
            fut.cancel()
            return CommandReply(ok=False, command=name, message="handler did not reply in time")
        self.stats.commands_handled += 1
        return reply

    def _dispatch(
        self, handler: CommandHandler, cmd: Command, fut: concurrent.futures.Future[CommandReply]
    ) -> None:
        """Loop thread: run the handler, complete `fut` with its reply."""
        if fut.cancelled():
            return

        def finish(result: object) -> None:
            if fut.cancelled():
                return
            if result is None:
                result = CommandReply(ok=True, command=cmd.name)
            if not isinstance(result, CommandReply):
                result = CommandReply(ok=False, command=cmd.name, message="handler returned no CommandReply")
            fut.set_result(result)

        try:
            result = handler(cmd)
        except Exception as exc:
            logger.exception("telemetry: handler of %s failed", cmd.name)
            finish(CommandReply(ok=False, command=cmd.name, message=f"handler failed: {exc}"))
            return
        if not inspect.isawaitable(result):
            finish(result)
            return
        task = asyncio.ensure_future(result)
        self._tasks.add(task)

        def done(t: asyncio.Future[Any]) -> None:
            self._tasks.discard(t)
            if t.cancelled():
                finish(CommandReply(ok=False, command=cmd.name, message="handler cancelled"))
            elif t.exception() is not None:
                finish(CommandReply(ok=False, command=cmd.name, message=f"handler failed: {t.exception()}"))
            else:
                finish(t.result())

        task.add_done_callback(done)
