"""The servo bus: the only I/O of the Feetech backend (asyncio over a non-blocking pyserial fd).

One transaction at a time (an asyncio.Lock: the bus is half-duplex, two requests on the wire would
collide). Each transaction: drain stale input, write the request, wait for the expected replies under
a deadline computed from the byte count at the baud rate plus a small margin (the SDKs wait 35-70 ms,
which lets one silent servo stall a 100 Hz loop for several cycles). Frames that repeat the request
byte for byte are the adapter's echo and are skipped. Timeouts and corrupt frames are retried up to
`retries` times, a policy set once for the whole bus (lerobot#4282 shows what per-robot retry counts do).

Replies whose error byte is non-zero are valid data: group reads return them with their error byte;
unicast calls raise `ServoFault` when `check=True`.
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from types import TracebackType
from typing import Any, Self

import serial

from uamflight.backends.feetech import codec
from uamflight.backends.feetech.codec import BROADCAST_ID, Packet
from uamflight.backends.feetech.registers import Register
from uamflight.errors import (
    ServoBusError,
    ServoChecksumError,
    ServoError,
    ServoFault,
    ServoProtocolError,
    ServoTimeout,
)

BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop
# Per-transaction slack beyond the wire time: USB turnaround (~1 ms on CH343/CP2102, FTDI with
# latency_timer = 1) plus scheduling. An FTDI left at its 16 ms latency timer needs a bigger margin.
DEFAULT_MARGIN_S = 0.004
_READ_CHUNK = 4096
_EMPTY_READS_CLOSED = 200


@dataclass(slots=True)
class BusStats:
    transactions: int = 0
    retries: int = 0
    timeouts: int = 0
    checksum_errors: int = 0
    protocol_errors: int = 0
    echoes_skipped: int = 0
    stale_bytes_drained: int = 0
    bytes_tx: int = 0
    bytes_rx: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class _Pending:
    """Replies collected for the transaction on the wire; resolves its future when all are in."""

    __slots__ = ("bad", "echo", "expect", "frames", "future", "replies", "stats", "stray")

    def __init__(self, echo: Packet, expect: Sequence[int], future: asyncio.Future[None], stats: BusStats):
        self.echo = echo
        self.expect = frozenset(expect)
        self.future = future
        self.replies: dict[int, Packet] = {}
        self.bad: list[ServoError] = []
        self.stray = 0
        self.frames = 0
        self.stats = stats

    def add(self, items: list[Packet | ServoError]) -> None:
        for item in items:
            if isinstance(item, Packet):
                if item == self.echo:
                    self.stats.echoes_skipped += 1
                    continue
                if item.servo_id in self.expect and item.servo_id not in self.replies:
                    self.replies[item.servo_id] = item
                    self.frames += 1
                else:
                    self.stray += 1
            else:
                self.bad.append(item)
                self.frames += 1
        if self.frames >= len(self.expect) and not self.future.done():
            self.future.set_result(None)


class FeetechBus:
    """A Feetech STS bus on one serial port. Use as `async with FeetechBus(port) as bus:`."""

    def __init__(
        self,
        port: str,
        baud: int = 1_000_000,
        retries: int = 2,
        margin_s: float = DEFAULT_MARGIN_S,
        return_delay_s: float = 0.0,
    ) -> None:
        self.port = port
        self.baud = baud
        self.retries = retries
        self.margin_s = margin_s
        # Return_Delay (address 7) before each reply; 0 when the servos are configured as LeRobot does.
        self.return_delay_s = return_delay_s
        self.byte_time_s = BITS_PER_BYTE / baud
        self.stats = BusStats()
        self._serial: Any = None
        self._fd = -1
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = asyncio.Lock()
        self._parser = codec.StreamParser()
        self._pending: _Pending | None = None
        self._failure: ServoBusError | None = None
        self._wire_free_at = 0.0
        self._empty_reads = 0

    # --- lifecycle ------------------------------------------------------------------------------------

    async def open(self) -> None:
        self._loop = asyncio.get_running_loop()
        try:
            self._serial = serial.serial_for_url(self.port, baudrate=self.baud, timeout=0, write_timeout=0)
            self._fd = self._serial.fileno()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise ServoBusError(f"cannot open servo port {self.port}: {exc}") from exc
        os.set_blocking(self._fd, False)
        self._loop.add_reader(self._fd, self._on_readable)

    async def close(self) -> None:
        if self._serial is None:
            return
        if self._loop is not None and self._fd >= 0:
            self._loop.remove_reader(self._fd)
        self._serial.close()
        self._serial = None
        self._fd = -1

    async def reopen(self) -> None:
        """Close the failed port and open its path again: an unplugged adapter that came back (its udev
        symlink points at the new device). ServoBusError while it is not there."""
        await self.close()
        self._failure = None
        self._empty_reads = 0
        self._parser.reset()
        await self.open()

    @property
    def failed(self) -> bool:
        """The port itself failed (read error, device gone): every transaction raises until `reopen`."""
        return self._failure is not None

    @property
    def failure(self) -> ServoBusError | None:
        """Why the port failed (None: it has not, or `reopen` cleared it)."""
        return self._failure

    async def __aenter__(self) -> Self:
        await self.open()
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    # --- timing ---------------------------------------------------------------------------------------

    def reply_window_s(self, rx_bytes: int, n_replies: int) -> float:
        """How long after the request left the wire the replies may take, margin included."""
        return rx_bytes * self.byte_time_s + n_replies * self.return_delay_s + self.margin_s

    def deadline_s(self, tx_bytes: int, rx_bytes: int, n_replies: int) -> float:
        """Worst-case duration of one attempt of a transaction on an idle bus [s]."""
        return tx_bytes * self.byte_time_s + self.reply_window_s(rx_bytes, n_replies)

    # --- I/O core -------------------------------------------------------------------------------------

    def _on_readable(self) -> None:
        try:
            data = os.read(self._fd, _READ_CHUNK)
        except BlockingIOError:
            return
        except OSError as exc:
            self._fail(ServoBusError(f"servo port {self.port} failed: {exc}"))
            return
        if not data:
            # A tty with VMIN = 0 reads 0 bytes when empty, and a wake-up whose bytes `_drain` already
            # took reads nothing too; only a long run of empty wake-ups means the device is gone.
            self._empty_reads += 1
            if self._empty_reads >= _EMPTY_READS_CLOSED:
                self._fail(ServoBusError(f"servo port {self.port} closed (device gone?)"))
            return
        self._empty_reads = 0
        self.stats.bytes_rx += len(data)
        pending = self._pending
        if pending is None:
            # nobody asked: a late reply from an earlier timed-out transaction, or an echo of a broadcast
            self.stats.stale_bytes_drained += len(data)
            return
        pending.add(self._parser.feed(data))

    def _fail(self, error: ServoBusError) -> None:
        self._failure = error
        if self._loop is not None and self._fd >= 0:
            self._loop.remove_reader(self._fd)
        if self._pending is not None and not self._pending.future.done():
            self._pending.future.set_exception(error)

    def _drain(self) -> None:
        """Drop whatever is already in the kernel buffer so a late reply cannot pass for this one."""
        while True:
            try:
                data = os.read(self._fd, _READ_CHUNK)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                error = ServoBusError(f"servo port {self.port} failed: {exc}")
                self._fail(error)
                raise error from exc
            if not data:
                break
            self.stats.stale_bytes_drained += len(data)
            self.stats.bytes_rx += len(data)
        self._parser.reset()

    async def _write(self, frame: bytes) -> None:
        assert self._loop is not None
        # The request occupies the wire after whatever is still being sent (a sync write has no reply,
        # so the next request may be queued in the kernel behind it).
        now = self._loop.time()
        self._wire_free_at = max(now, self._wire_free_at) + len(frame) * self.byte_time_s
        view = memoryview(frame)
        while view:
            try:
                n = os.write(self._fd, view)
            except BlockingIOError:
                n = 0
            except OSError as exc:
                error = ServoBusError(f"servo port {self.port} failed: {exc}")
                self._fail(error)
                raise error from exc
            view = view[n:]
            if view:
                writable: asyncio.Future[None] = self._loop.create_future()
                self._loop.add_writer(self._fd, writable.set_result, None)
                try:
                    async with asyncio.timeout(self.margin_s + len(view) * self.byte_time_s):
                        await writable
                except TimeoutError:
                    raise ServoBusError(f"servo port {self.port}: write stalled") from None
                finally:
                    self._loop.remove_writer(self._fd)
        self.stats.bytes_tx += len(frame)

    async def _attempt(self, frame: bytes, expect: Sequence[int], data_len: int) -> dict[int, Packet]:
        if self._serial is None or self._loop is None:
            raise ServoBusError(f"servo port {self.port} is not open")
        if self._failure is not None:
            raise self._failure
        self.stats.transactions += 1
        if not expect:
            # A sync write or a broadcast: no reply to tell from a late one, so nothing to drain or collect
            # (whatever comes meanwhile, an echo, is the reader's stale bytes). The cycle's second half.
            await self._write(frame)
            return {}
        self._drain()
        future: asyncio.Future[None] = self._loop.create_future()
        pending = _Pending(codec.parse_frame(frame), expect, future, self.stats)
        self._pending = pending
        try:
            await self._write(frame)
            rx_bytes = len(expect) * codec.status_size(data_len)
            deadline = self._wire_free_at + self.reply_window_s(rx_bytes, len(expect))
            t_start = self._loop.time()
            try:
                async with asyncio.timeout_at(deadline):
                    await future
            except TimeoutError:
                pass
        finally:
            self._pending = None
            if future.done() and not future.cancelled():
                future.exception()  # failed under a write that raised it already: seen, not "never retrieved"
        replies = pending.replies
        missing = tuple(i for i in expect if i not in replies)
        for servo_id, packet in replies.items():
            if len(packet.params) != data_len:
                self.stats.protocol_errors += 1
                raise ServoProtocolError(
                    servo_id,
                    f"servo {servo_id}: reply has {len(packet.params)} data bytes, expected {data_len}",
                )
        if not missing:
            return replies
        if pending.bad:
            self.stats.checksum_errors += len(pending.bad)
            raise pending.bad[0]
        self.stats.timeouts += 1
        received = {i: (p.code, p.params) for i, p in replies.items()}
        raise ServoTimeout(missing, deadline - t_start, received)

    async def transact(
        self, frame: bytes, expect: Sequence[int] = (), data_len: int = 0
    ) -> dict[int, Packet]:
        """Send `frame`, collect one status packet of `data_len` data bytes from each ID in `expect`.

        Retries timeouts, checksum and protocol errors up to `retries` times; raises the last error.
        """
        async with self._lock:
            attempt = 0
            while True:
                try:
                    return await self._attempt(frame, expect, data_len)
                except (ServoTimeout, ServoChecksumError, ServoProtocolError):
                    if attempt >= self.retries:
                        raise
                    attempt += 1
                    self.stats.retries += 1

    # --- instructions ---------------------------------------------------------------------------------

    @staticmethod
    def _checked(packet: Packet, check: bool) -> Packet:
        if check and packet.code:
            raise ServoFault(packet.servo_id, packet.code, codec.flag_names(packet.code))
        return packet

    async def ping(self, servo_id: int, check: bool = False) -> int:
        """The servo's error byte; raises ServoTimeout when nobody answers."""
        replies = await self.transact(codec.ping(servo_id), (servo_id,), 0)
        return self._checked(replies[servo_id], check).code

    async def read(self, servo_id: int, address: int, length: int, check: bool = True) -> Packet:
        replies = await self.transact(codec.read(servo_id, address, length), (servo_id,), length)
        return self._checked(replies[servo_id], check)

    async def write(self, servo_id: int, address: int, data: bytes, check: bool = True) -> int:
        """Write and wait for the status reply (none for broadcast). Returns the error byte."""
        expect = () if servo_id == BROADCAST_ID else (servo_id,)
        replies = await self.transact(codec.write(servo_id, address, data), expect, 0)
        return self._checked(replies[servo_id], check).code if expect else 0

    async def reg_write(self, servo_id: int, address: int, data: bytes, check: bool = True) -> int:
        expect = () if servo_id == BROADCAST_ID else (servo_id,)
        replies = await self.transact(codec.reg_write(servo_id, address, data), expect, 0)
        return self._checked(replies[servo_id], check).code if expect else 0

    async def action(self) -> None:
        await self.transact(codec.action(BROADCAST_ID))

    async def sync_read(self, address: int, length: int, servo_ids: Sequence[int]) -> dict[int, Packet]:
        """`length` bytes at `address` from every servo; Packet.code holds each one's error byte."""
        return await self.transact(codec.sync_read(address, length, servo_ids), tuple(servo_ids), length)

    async def sync_write(self, address: int, length: int, data_by_id: Mapping[int, bytes]) -> None:
        await self.transact(codec.sync_write(address, length, data_by_id))

    async def read_register(self, servo_id: int, reg: Register, check: bool = True) -> int:
        packet = await self.read(servo_id, reg.address, reg.size, check)
        return codec.decode_register(reg, packet.params)

    async def write_register(self, servo_id: int, reg: Register, value: int, check: bool = True) -> int:
        return await self.write(servo_id, reg.address, codec.encode_register(reg, value), check)
