"""Zenoh session opening (both ends) and the application-level command authentication.

Two layers guard the command queryable:
1. Zenoh user/password transport auth: a peer that connects to our listener must be in the `user:password`
   dictionary file, or no session forms. That failure is silent (notes B8): `open()` returns and simply
   has no peers, so `open_session` checks `info.peers_zid()` whenever connect endpoints are configured.
2. A per-ground-station shared token: each command carries `gs_id`, a fresh nonce and
   HMAC-SHA256(token, name | nonce | payload) in the query attachment. The vehicle compares the MAC in
   constant time and rejects a nonce it has seen recently, so a sniffed command cannot simply be replayed
   and a session that got through layer 1 (or a misconfigured open router) still cannot command.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
import secrets
import time
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from uamflight.errors import ConfigError, UamError

_ID_RE = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
# Nonces remembered against replay; older ones fall out (a replay of a very old command is then accepted).
_NONCE_MEMORY = 4096
# A real attachment is ~150 bytes ({gs, nonce, mac}); anything much longer is not ours (and a deeply
# nested one would exhaust the JSON decoder's recursion).
MAX_ATTACHMENT_BYTES = 1024


class TelemetryError(UamError):
    """The telemetry session could not be opened as configured (unreachable peer, refused credentials)."""


def zenoh_config(
    *,
    mode: str = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    multicast_scouting: bool = False,
    user: str | None = None,
    password: str | None = None,
    dictionary_file: str | None = None,
    connect_timeout_s: float = 2.0,
) -> zenoh.Config:
    cfg: dict[str, Any] = {
        "mode": mode,
        "listen": {"endpoints": list(listen)},
        # exit_on_failure + timeout_ms: an unreachable endpoint raises instead of retrying forever (B2).
        "connect": {
            "endpoints": list(connect),
            "timeout_ms": int(connect_timeout_s * 1000),
            "exit_on_failure": bool(connect),
        },
        "scouting": {"multicast": {"enabled": multicast_scouting}, "gossip": {"enabled": multicast_scouting}},
        # A 1 s lease: a dead link drops the liveliness token within ~1 s instead of 10 s (B6).
        "transport": {"link": {"tx": {"lease": 1000, "keep_alive": 4}}},
    }
    usrpwd: dict[str, str] = {}
    if user is not None and password is not None:
        usrpwd.update(user=user, password=password)
    if dictionary_file is not None:
        usrpwd["dictionary_file"] = dictionary_file
    if usrpwd:
        cfg["transport"]["auth"] = {"usrpwd": usrpwd}
    zcfg = zenoh.Config.from_json5(json.dumps(cfg))
    # Express puts take one batch each and DROP discards a put that finds its priority queue full for
    # 1 ms; the default 2 batches lose torque samples whenever the tx thread is descheduled that long.
    for prio in ("data_high", "data"):
        zcfg.insert_json5(f"transport/link/tx/queue/size/{prio}", "8")
    return zcfg


def open_session(cfg: zenoh.Config, connect: Sequence[str], timeout_s: float) -> zenoh.Session:
    """Open a session; with connect endpoints, raise `TelemetryError` unless a peer answers in time."""
    why = (
        f"no Zenoh peer on {', '.join(connect)} after {timeout_s:.1f} s: the endpoint is down or our "
        "user/password was refused (Zenoh rejects bad credentials silently)"
    )
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        # With connect endpoints, open() itself times out on a refused handshake as on a dead endpoint.
        raise TelemetryError(why if connect else f"cannot open the Zenoh session: {exc}") from exc
    if not connect:
        return session
    # Start-up only (not a control decision), and wall time on purpose: the Zenoh transport is a real
    # network connection whatever clock the mission runs on (in SITL the publisher opens in a thread).
    deadline = time.monotonic() + timeout_s
    while not session.info.peers_zid() and not session.info.routers_zid():
        if time.monotonic() > deadline:
            session.close()  # type: ignore[no-untyped-call]
            raise TelemetryError(why)
        time.sleep(0.02)
    return session


def read_secret(path: str) -> str:
    """First line of a secret file (password or token), stripped."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror or exc}"]) from exc
    line = text.strip().splitlines()[0].strip() if text.strip() else ""
    if not line:
        raise ConfigError([f"{path}: empty secret file"])
    return line


def read_ground_stations(path: str) -> dict[str, bytes]:
    """`id:token` lines (blank lines and `#` comments skipped) -> {id: token bytes}."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror or exc}"]) from exc
    out: dict[str, bytes] = {}
    problems = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        gs_id, sep, token = line.partition(":")
        if not sep or not _ID_RE.match(gs_id) or len(token) < 16:
            problems.append(f"{path}: line {n}: expected `id:token` with a token of at least 16 characters")
            continue
        out[gs_id] = token.encode()
    if problems:
        raise ConfigError(problems)
    return out


def _mac(token: bytes, name: str, nonce: str, payload: bytes) -> str:
    msg = name.encode() + b"|" + nonce.encode() + b"|" + payload
    return hmac.new(token, msg, hashlib.sha256).hexdigest()


def sign_command(gs_id: str, token: bytes, name: str, payload: bytes) -> bytes:
    """The query attachment of one command: JSON {gs, nonce, mac}."""
    nonce = secrets.token_hex(16)
    return json.dumps({"gs": gs_id, "nonce": nonce, "mac": _mac(token, name, nonce, payload)}).encode()


class CommandAuth:
    """Checks a command's attachment against the configured ground stations (thread-safe enough: it is
    only called from the queryable callback, which Zenoh serializes per queryable)."""

    def __init__(self, ground_stations: dict[str, bytes]) -> None:
        self._stations = dict(ground_stations)
        self._seen: OrderedDict[str, None] = OrderedDict()
        # A throwaway key so an unknown id costs the same HMAC as a known one (no timing oracle on ids).
        self._dummy = os.urandom(32)

    def check(self, name: str, payload: bytes, attachment: bytes | None) -> tuple[str | None, str]:
        """(ground-station id, "") when authorized, else (claimed id or None, why refused)."""
        if not attachment:
            return None, "no credentials"
        if len(attachment) > MAX_ATTACHMENT_BYTES:
            return None, "malformed credentials (too long)"
        try:
            att = json.loads(attachment)
            gs_id, nonce, mac = att["gs"], att["nonce"], att["mac"]
            # JSON may carry lone surrogates ("\ud800"), which cannot be encoded for the HMAC
            ok = all(isinstance(v, str) and v.encode() is not None for v in (gs_id, nonce, mac))
        except (ValueError, KeyError, TypeError, RecursionError):
            ok = False
        if not ok:
            return None, "malformed credentials"
        token = self._stations.get(gs_id)
        expected = _mac(token if token is not None else self._dummy, name, nonce, payload)
        good = hmac.compare_digest(expected.encode(), mac.encode())
        if token is None or not good:
            return gs_id[:64], "unknown ground station or bad signature"
        if nonce in self._seen:
            return gs_id, "replayed nonce"
        self._seen[nonce] = None
        if len(self._seen) > _NONCE_MEMORY:
            self._seen.popitem(last=False)
        return gs_id, ""
