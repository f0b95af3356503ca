"""Run `python -m uamflight_sim.wire.server --control` as a child process and talk to it (wire SITL, tests).

Light on purpose: no pybullet here, the physics lives in the child. The child's stdout carries one
JSON object per line (the ready event, replies, the end event with the ground truth); other lines
(pybullet's banner) are skipped.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import sys
from pathlib import Path
from typing import Any


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port nobody is bound to right now (tests run in parallel)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now (a Zenoh listener per test)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class BridgeError(RuntimeError):
    pass


class BridgeProcess:
    def __init__(self, proc: asyncio.subprocess.Process, ready: dict[str, Any]) -> None:
        self.proc = proc
        self.pty: str = ready.get("pty", "")
        self.port: int = int(ready["port"])
        self.roof: dict[str, Any] | None = ready.get("roof")  # the world's roof plane (RoofPlane's fields)
        self._lock = asyncio.Lock()
        self.truth: dict[str, Any] | None = None

    @classmethod
    async def start(
        cls,
        port: int,
        *,
        scenario: str | Path | None = None,
        slope_deg: float | None = None,
        seed: int | None = None,
        vehicle: str | Path | None = None,
        extra: tuple[str, ...] = (),
        ready_timeout_s: float = 60.0,
        stderr: int | None = asyncio.subprocess.DEVNULL,
    ) -> BridgeProcess:
        args = [sys.executable, "-m", "uamflight_sim.wire.server", "--control", "--port", str(port), *extra]
        if scenario is not None:
            args += ["--scenario", str(scenario)]
        if slope_deg is not None:
            args += ["--slope", str(slope_deg)]
        if seed is not None:
            args += ["--seed", str(seed)]
        if vehicle is not None:
            args += ["--vehicle", str(vehicle)]
        proc = await asyncio.create_subprocess_exec(
            *args,
            stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
            stderr=stderr,
            limit=64 * 1024 * 1024,  # the end event carries the whole true path
        )
        try:
            async with asyncio.timeout(ready_timeout_s):
                ready = await _read_json(proc)
        except BaseException:
            await _kill(proc)
            raise
        if ready.get("event") != "ready":
            await _kill(proc)
            raise BridgeError(f"bridge did not start: {ready}")
        return cls(proc, ready)

    async def _next_json(self) -> dict[str, Any]:
        return await _read_json(self.proc)

    async def request(self, cmd: str, timeout_s: float = 10.0, **kw: Any) -> Any:
        async with self._lock, asyncio.timeout(timeout_s):
            assert self.proc.stdin is not None
            self.proc.stdin.write((json.dumps({"cmd": cmd, **kw}) + "\n").encode())
            await self.proc.stdin.drain()
            while True:
                obj = await self._next_json()
                if "error" in obj:
                    raise BridgeError(obj["error"])
                if obj.get("event") == "end":
                    self.truth = obj["truth"]
                    raise BridgeError("the bridge ended")
                if obj.get("reply") == cmd:
                    return obj["data"]

    async def status(self) -> dict[str, Any]:
        return dict(await self.request("status"))

    async def set_link(self, up: bool) -> None:
        await self.request("link", up=up)

    async def stop(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """End the world and return its ground truth."""
        async with self._lock:
            if self.truth is None:
                assert self.proc.stdin is not None
                with contextlib.suppress(ConnectionError):
                    self.proc.stdin.write(b'{"cmd": "stop"}\n')
                    await self.proc.stdin.drain()
                async with asyncio.timeout(timeout_s):
                    while True:
                        obj = await self._next_json()
                        if obj.get("event") == "end":
                            self.truth = obj["truth"]
                            break
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(timeout_s):
                    await self.proc.wait()
        await self.kill()
        return self.truth

    async def kill(self) -> None:
        await _kill(self.proc)


async def _read_json(proc: asyncio.subprocess.Process) -> dict[str, Any]:
    assert proc.stdout is not None
    while True:
        line = await proc.stdout.readline()
        if not line:
            raise BridgeError(f"bridge exited (code {await proc.wait()})")
        try:
            obj = json.loads(line)
        except ValueError:
            continue  # not ours (pybullet prints its build banner)
        if isinstance(obj, dict):
            return obj


async def _kill(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        await proc.wait()
