"""backends/mavsdk/serial_link.py on a real pseudo-terminal: the direct sample path on a serial line.

The autopilot side writes MAVLink bytes cut anywhere, with garbage and a damaged frame among them; a UDP
socket plays MAVSDK. The samples reach their handlers with their values, every other good frame reaches
MAVSDK, what MAVSDK sends comes out on the line, and an unplugged adapter is opened again when it is back.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import random
import socket
import tty
from collections.abc import Callable
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from uamflight.backends.mavsdk.serial_link import REOPEN_S, SerialSampleSplitter
from uamflight.backends.mavsdk.splitter import SampleHandlers

LINK = mav.MAVLink(None, srcSystem=1, srcComponent=1)


def _handlers(gyro: Callable[..., None], motors: Callable[..., None]) -> SampleHandlers:
    return SampleHandlers(gyro, motors, position=lambda *a: None, attitude=lambda *a: None)


def _pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def _imu(k: int) -> bytes:
    fields = (1000 * k, 0, 0, -9.8, 0.01 * k, -0.5, 0.25, 0, 0, 0, 0, 0, 0, 0, 0)
    return bytes(mav.MAVLink_highres_imu_message(*fields).pack(LINK))


def _heartbeat() -> bytes:
    return bytes(mav.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3).pack(LINK))


def _aos(k: int) -> bytes:
    return bytes(mav.MAVLink_actuator_output_status_message(2000 * k, 4, [0.25] * 4 + [0.0] * 28).pack(LINK))


async def _until(cond: Callable[[], bool], timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not cond():  # noqa: ASYNC110 (polling what the loop's reader callbacks filled in)
            await asyncio.sleep(0.01)


async def test_samples_to_their_handlers_the_rest_to_mavsdk_and_back_out_on_the_line(tmp_path: Path) -> None:
    master, slave, path = _pty()
    gyro: list[tuple[int, float, float, float]] = []
    motors: list[tuple[int, int, tuple[float, ...]]] = []
    link = SerialSampleSplitter(
        path, 921_600, _handlers(lambda *a: gyro.append(a), lambda *a: motors.append(a))
    )
    url = link.open(asyncio.get_running_loop())
    mavsdk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mavsdk.bind(("127.0.0.1", 0))
    mavsdk.setblocking(False)
    port = int(url.rsplit(":", 1)[1])
    try:
        # MAVSDK speaks first (udpout: its heartbeat), and that comes out on the line whole
        hb_gcs = bytes(mav.MAVLink_heartbeat_message(18, 8, 0, 0, 0, 3).pack(mav.MAVLink(None, 245, 190)))
        mavsdk.sendto(hb_gcs, ("127.0.0.1", port))
        got = b""
        async with asyncio.timeout(2.0):
            while len(got) < len(hb_gcs):
                await asyncio.sleep(0.01)
                with contextlib.suppress(BlockingIOError):
                    got += os.read(master, 4096)
        assert got == hb_gcs
        # the autopilot: samples, heartbeats, garbage and one damaged frame, written in random pieces
        damaged = bytearray(_heartbeat())
        damaged[12] ^= 0x01
        stream = b""
        for k in range(50):
            stream += _imu(k) + (b"\xfd\x07garbage" if k % 7 == 0 else b"") + _aos(k)
            stream += bytes(damaged) if k == 20 else _heartbeat()
        rng = random.Random(5)
        os.set_blocking(master, True)
        i = 0
        while i < len(stream):
            n = rng.randint(1, 200)
            os.write(master, stream[i : i + n])
            i += n
            await asyncio.sleep(0)
        await _until(lambda: len(gyro) == 50 and len(motors) == 50)
        assert gyro[7] == (7000, pytest.approx(0.07), -0.5, 0.25)
        assert motors[3][:2] == (6000, 4) and motors[3][2][:5] == (0.25, 0.25, 0.25, 0.25, 0.0)
        forwarded = b""
        async with asyncio.timeout(2.0):
            while forwarded.count(_heartbeat()) < 49:
                await asyncio.sleep(0.01)
                with contextlib.suppress(BlockingIOError):
                    forwarded += mavsdk.recv(65_535)
        assert forwarded == _heartbeat() * 49  # the samples not, the damaged one not
        assert link.framer.stats.crc_errors >= 1 and link.framer.stats.bytes_skipped > 0
        assert link.stats.imu == 50 and link.stats.motors == 50 and link.error is None
    finally:
        link.close()
        mavsdk.close()
        os.close(master)
        os.close(slave)


async def test_an_unplugged_adapter_is_opened_again_on_its_path(tmp_path: Path) -> None:
    first_master, first_slave, first = _pty()
    stable = tmp_path / "ttyFC"  # the udev symlink, as for the servo adapter
    stable.symlink_to(first)
    gyro: list[tuple[int, float, float, float]] = []
    link = SerialSampleSplitter(str(stable), 921_600, _handlers(lambda *a: gyro.append(a), lambda *a: None))
    link.open(asyncio.get_running_loop())
    try:
        os.write(first_master, _imu(1))
        await _until(lambda: len(gyro) == 1)
        os.close(first_slave)
        os.close(first_master)  # unplugged: the line reads EIO
        await _until(lambda: link.port_errors >= 1)
        second_master, second_slave, second = _pty()  # back, as another device
        stable.unlink()
        stable.symlink_to(second)
        try:
            async with asyncio.timeout(5 * REOPEN_S + 2.0):
                while len(gyro) < 2:
                    os.write(second_master, _imu(2))
                    await asyncio.sleep(0.1)
            assert gyro[-1][0] == 2000
        finally:
            os.close(second_master)
            os.close(second_slave)
    finally:
        link.close()
