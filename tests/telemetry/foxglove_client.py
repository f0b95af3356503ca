"""A minimal Foxglove WebSocket client (subprotocol foxglove.sdk.v1) for the live-view tests."""

from __future__ import annotations

import asyncio
import json
import struct
from typing import Any

from websockets.asyncio.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"


async def first_messages(
    port: int, topics: set[str], timeout_s: float = 60.0
) -> tuple[dict[str, Any], dict[str, dict[str, Any]], dict[str, tuple[int, bytes]]]:
    """Connect (retrying until the server is up), subscribe to `topics`, return (server info, channels by
    topic, topic -> (log time [ns], payload)) once each topic has delivered one message."""
    async with asyncio.timeout(timeout_s):
        while True:
            try:
                ws = await connect(
                    f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None, compression=None
                )
                break
            except OSError:
                await asyncio.sleep(0.2)
        async with ws:
            assert ws.subprotocol == SUBPROTOCOL
            info: dict[str, Any] = {}
            channels: dict[str, dict[str, Any]] = {}
            subscribed: dict[int, str] = {}
            got: dict[str, tuple[int, bytes]] = {}
            async for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "serverInfo":
                        info = msg
                    elif msg["op"] == "advertise":
                        subs = []
                        for ch in msg["channels"]:
                            channels[ch["topic"]] = ch
                            if ch["topic"] in topics:
                                sub_id = len(subscribed) + 1
                                subscribed[sub_id] = ch["topic"]
                                subs.append({"id": sub_id, "channelId": ch["id"]})
                        if subs:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    continue
                if frame[0] == 0x01:  # MessageData: u32 subscription id, u64 log time, payload
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    topic = subscribed[sub_id]
                    got.setdefault(topic, (log_time, bytes(frame[13:])))
                    if set(got) >= topics:
                        return info, channels, got
    raise AssertionError("the server closed before every topic arrived")
