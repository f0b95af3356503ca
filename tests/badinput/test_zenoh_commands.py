"""Hostile Zenoh command queries: malformed JSON, wrong types, huge payloads, missing or forged credentials.

`CommandDesk.handle` (what the queryable callback runs) always returns a `CommandReply` (a refusal counted in
`commands_refused`, or a "bad request"), never raises; no handler runs for an unauthorized query. A few go
through a real loopback session too.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uamflight.config.app import TelemetryConfig
from uamflight.telemetry.commands import MAX_COMMAND_PAYLOAD_BYTES, Command
from uamflight.telemetry.messages import CommandReply
from uamflight.telemetry.session import MAX_ATTACHMENT_BYTES, sign_command
from uamflight.telemetry.zenoh import TelemetryPublisher

GS_ID, TOKEN = "gs1", "0123456789abcdef-good-token"


@pytest.fixture(scope="module")
def publisher(tmp_path_factory: pytest.TempPathFactory) -> TelemetryPublisher:
    d = tmp_path_factory.mktemp("gs")
    (d / "gs.txt").write_text(f"{GS_ID}:{TOKEN}\n")
    pub = TelemetryPublisher("v1", TelemetryConfig(enabled=True, ground_stations_file=str(d / "gs.txt")))
    calls: list[Command] = []

    def on_abort(c: Command) -> CommandReply:
        calls.append(c)
        return CommandReply(ok=True, command="abort")

    pub.on_command("abort", on_abort)
    pub.calls = calls  # type: ignore[attr-defined]
    return pub  # never started: no session, only the command path


def _att(payload: bytes, name: str = "abort", **over: object) -> bytes:
    att = json.loads(sign_command(GS_ID, TOKEN.encode(), name, payload))
    att.update(over)
    return json.dumps(att).encode()


ATTACHMENTS: list[tuple[str, bytes | None]] = [
    ("none", None),
    ("empty", b""),
    ("not_json", b"not json"),
    ("binary", bytes(range(256))),
    ("json_list", b"[1, 2, 3]"),
    ("json_number", b"42"),
    ("missing_mac", b'{"gs": "gs1", "nonce": "n"}'),
    ("numbers", b'{"gs": 1, "nonce": 2, "mac": 3}'),
    ("nulls", b'{"gs": null, "nonce": null, "mac": null}'),
    ("nested", b'{"gs": {"a": 1}, "nonce": [], "mac": {}}'),
    ("surrogate_mac", b'{"gs": "gs1", "nonce": "n", "mac": "\\ud800"}'),
    ("surrogate_nonce", b'{"gs": "gs1", "nonce": "\\ud800", "mac": "x"}'),
    ("deep", b"[" * 100_000),
    ("huge", b'{"gs": "' + b"g" * 1_000_000 + b'"}'),
    ("unknown_gs", b'{"gs": "intruder", "nonce": "n", "mac": "00"}'),
    ("bad_mac", b'{"gs": "gs1", "nonce": "n", "mac": "00"}'),
    ("invalid_utf8", b'{"gs": "\xff\xfe", "nonce": "n", "mac": "x"}'),
]


@pytest.mark.parametrize("att", ATTACHMENTS, ids=[a[0] for a in ATTACHMENTS])
@pytest.mark.parametrize("payload", [b"{}", b"", b'{"reason": "x"}'])
def test_unauthorized_queries_are_refused_and_counted(
    publisher: TelemetryPublisher, att: tuple[str, bytes | None], payload: bytes
) -> None:
    before = publisher.stats.commands_refused
    calls = len(publisher.calls)  # type: ignore[attr-defined]
    reply = publisher._desk.handle("abort", payload, att[1])
    assert isinstance(reply, CommandReply)
    assert not reply.ok and reply.refused
    assert publisher.stats.commands_refused == before + 1
    assert len(publisher.calls) == calls  # type: ignore[attr-defined]


def test_a_replayed_signature_is_refused(publisher: TelemetryPublisher) -> None:
    att = _att(b"{}", "status")
    publisher._desk.handle("status", b"{}", att)
    reply = publisher._desk.handle("status", b"{}", att)
    assert reply.refused and "replayed" in reply.message


BAD_NAMES = ["", "ABORT", "abort\n", "a" * 33, "cmd/abort", "../abort", "\ud800", "abort;rm", "é"]


@pytest.mark.parametrize("name", BAD_NAMES, ids=[repr(n)[:12] for n in BAD_NAMES])
def test_bad_command_names_are_refused(publisher: TelemetryPublisher, name: str) -> None:
    reply = publisher._desk.handle(name, b"{}", _att(b"{}", "abort"))
    assert not reply.ok and reply.refused


def test_oversized_payload_is_refused_unread(publisher: TelemetryPublisher) -> None:
    big = b'{"reason": "' + b"x" * MAX_COMMAND_PAYLOAD_BYTES + b'"}'
    reply = publisher._desk.handle("abort", big, _att(big))
    assert reply.refused and "payload" in reply.message


def test_oversized_attachment_is_refused(publisher: TelemetryPublisher) -> None:
    reply = publisher._desk.handle("abort", b"{}", b"x" * (MAX_ATTACHMENT_BYTES + 1))
    assert reply.refused


# Signed correctly, but the request itself is bad: answered "bad request", the handler never runs.
BAD_REQUESTS = [
    b"not json",
    b"[]",
    b"null",
    b'{"reason": 5}',
    b'{"reason": "' + b"r" * 300 + b'"}',
    b'{"args": {"a": [1, 2]}}',
    b'{"args": "x"}',
    b'{"unknown": 1}',
    b"\xff\xfe\xfd",
    b'{"reason": "\\ud800"}',
    b"{" * 5000,
    b'{"args": {"a": 1e999}}',
]


@pytest.mark.parametrize("payload", BAD_REQUESTS, ids=[p[:10].hex() for p in BAD_REQUESTS])
def test_signed_but_malformed_requests_get_a_bad_request_reply(
    publisher: TelemetryPublisher, payload: bytes
) -> None:
    calls = len(publisher.calls)  # type: ignore[attr-defined]
    reply = publisher._desk.handle("abort", payload, _att(payload))
    assert isinstance(reply, CommandReply) and not reply.ok
    assert not reply.refused and reply.message.startswith("bad request"), reply.message
    assert len(publisher.calls) == calls  # type: ignore[attr-defined]


@settings(max_examples=300, deadline=None)
@given(
    name=st.text(max_size=40),
    payload=st.binary(max_size=300),
    attachment=st.one_of(st.none(), st.binary(max_size=300), st.text(max_size=200).map(str.encode)),
)
def test_any_query_gets_a_reply_and_never_raises(
    publisher: TelemetryPublisher, name: str, payload: bytes, attachment: bytes | None
) -> None:
    calls = len(publisher.calls)  # type: ignore[attr-defined]
    reply = publisher._desk.handle(name, payload, attachment)
    assert isinstance(reply, CommandReply) and not reply.ok
    assert len(publisher.calls) == calls  # type: ignore[attr-defined]


@settings(max_examples=200, deadline=None)
@given(payload=st.binary(max_size=200))
def test_signed_random_payloads_are_answered(publisher: TelemetryPublisher, payload: bytes) -> None:
    # A handler but no loop bound: a valid request gets "no event loop", the others "bad request".
    reply = publisher._desk.handle("abort", payload, _att(payload))
    assert isinstance(reply, CommandReply) and not reply.ok and not reply.refused


# --- a real loopback session ------------------------------------------------------------------------------


@pytest.mark.slow
async def test_hostile_queries_over_a_real_session(tmp_path: Path) -> None:
    import zenoh

    from tests.telemetry.conftest import _free_port
    from uamflight.telemetry.session import open_session, zenoh_config

    (tmp_path / "gs.txt").write_text(f"{GS_ID}:{TOKEN}\n")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    cfg = TelemetryConfig(enabled=True, listen=(endpoint,), ground_stations_file=str(tmp_path / "gs.txt"))
    handled: list[str] = []
    async with TelemetryPublisher("v1", cfg) as pub:

        def on_abort(c: Command) -> None:
            handled.append(c.name)

        pub.on_command("abort", on_abort)
        zcfg = zenoh_config(listen=(), connect=(endpoint,), multicast_scouting=False)
        session = await asyncio.to_thread(open_session, zcfg, (endpoint,), 2.0)
        try:

            def ask(payload: bytes, attachment: bytes | None) -> list[dict[str, object]]:
                kw: dict[str, object] = {"payload": payload, "timeout": 3.0}
                if attachment is not None:
                    kw["attachment"] = attachment
                out = []
                for r in session.get("uam/v1/cmd/abort", **kw):  # type: ignore[call-overload]
                    if r.ok is not None:
                        out.append(json.loads(r.ok.payload.to_bytes()))
                return out

            for payload, att in [
                (b"{}", None),
                (b"{}", b"[" * 50_000),
                (b"x" * 200_000, _att(b"")),
                (b"{}", b'{"gs": "gs1", "nonce": "n", "mac": "\\ud800"}'),
                (b"not json", _att(b"not json")),
            ]:
                replies = await asyncio.to_thread(ask, payload, att)
                assert len(replies) == 1 and replies[0]["ok"] is False, replies
            assert handled == []
            good = await asyncio.to_thread(ask, b"{}", _att(b"{}"))
            assert good[0]["ok"] is True and handled == ["abort"]  # still serving after the garbage
            assert pub.stats.commands_dropped == 0
        finally:
            session.close()  # type: ignore[no-untyped-call]
    del zenoh
