"""A command flood on the vehicle's Zenoh command topic: `python -m uamflight_sim.wire.flood` (issue #21).

Another machine on the vehicle's network (a broken ground station, an attacker) sending `uam/<id>/cmd/*`
queries as fast as it can: forged signatures, no signature, malformed payloads and, with `--oversized`,
payloads over the desk's limit. Queries are sent without waiting for their replies (a callback counts
them), paced to `--rate` per second for `--duration` seconds. At the end (or SIGTERM) it prints one JSON
line: {"sent", "replies", "refused", "seconds"}. Its own process, so its CPU is not the app's.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections.abc import Sequence

from uamflight.telemetry.commands import MAX_COMMAND_PAYLOAD_BYTES
from uamflight.telemetry.session import open_session, sign_command, zenoh_config

TICK_S = 0.01
COMMANDS = ("abort", "confirm", "land", "nope")


def _payloads(oversized: bool) -> list[tuple[bytes, bytes | None]]:
    """(payload, attachment) kinds, sent in turn."""
    ok = b'{"reason": "flood"}'
    kinds: list[tuple[bytes, bytes | None]] = [
        (ok, sign_command("gs-forger", b"not-the-token-" * 2, "abort", ok)),  # forged signature
        (ok, None),  # unsigned
        (b"\xff{not json", b"\x00garbage"),  # malformed payload and attachment
    ]
    if oversized:
        kinds.append((b"x" * (2 * MAX_COMMAND_PAYLOAD_BYTES), None))
    return kinds


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m uamflight_sim.wire.flood", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--connect", required=True, help="the vehicle's Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--prefix", required=True, help="the vehicle's key prefix, e.g. uam/sim")
    ap.add_argument("--rate", type=float, default=10_000.0, help="queries per second")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds")
    ap.add_argument("--oversized", action="store_true", help="every fourth payload over the desk's limit")
    args = ap.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(zenoh_config(mode="peer", connect=(args.connect,)), (args.connect,), 5.0)
    counts = {"replies": 0, "refused": 0}
    lock = threading.Lock()

    def on_reply(rep: object) -> None:
        ok = getattr(rep, "ok", None)
        with lock:
            counts["replies"] += 1
            if ok is not None and b'"refused":true' in ok.payload.to_bytes().replace(b" ", b""):
                counts["refused"] += 1

    kinds = _payloads(args.oversized)
    sent = 0
    t0 = time.monotonic()
    # Wall time on purpose: this stands in for another machine, which knows nothing of the vehicle's clock.
    while not stop.is_set() and (now := time.monotonic()) - t0 < args.duration:
        # Behind (a query costs this process more than 1/rate): send what one tick allows, never catch
        # up past the end; the report says what rate was reached.
        due = min(int((now - t0) * args.rate), sent + max(1, int(args.rate * TICK_S)))
        while sent < due:
            payload, attachment = kinds[sent % len(kinds)]
            key = f"{args.prefix}/cmd/{COMMANDS[sent % len(COMMANDS)]}"
            session.get(key, on_reply, payload=payload, attachment=attachment, timeout=1.0)
            sent += 1
        stop.wait(max(0.0, t0 + (sent / args.rate) - time.monotonic()))
    seconds = time.monotonic() - t0
    stop.wait(1.0)  # the last replies
    with lock:
        out = {"sent": sent, **counts, "seconds": round(seconds, 3)}
    session.close()  # type: ignore[no-untyped-call]
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
