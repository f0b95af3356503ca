"""The autopilot's serial link, owned by the app: `flight.sample_path: direct` on a `serial://` url.

The same split as splitter.py's on UDP (the samples and the pose decoded here, every other frame to
MAVSDK over loopback, what MAVSDK sends back out on the line), for the lab's usual wiring: the
flight controller's TELEM2 on the companion's UART or a USB-serial adapter. A serial line is a byte
stream: frames are cut out of it and checked by their CRC (framer.py, with the CRC_EXTRA table of every
dialect pymavlink knows), garbage skipped and counted. The frames of one read go to MAVSDK as one
datagram. What MAVSDK sends is written without blocking; what the line cannot take yet waits (at most
`MAX_PENDING_OUT` bytes; beyond, the oldest is dropped and counted: a line too slow for its traffic
loses it, as the autopilot's own buffers would). A read or write error (the adapter unplugged) closes the
port and opens its path again every `REOPEN_S` until it is back; the flight's link watchdog sees the
silence meanwhile.
"""

from __future__ import annotations

import asyncio
import os
import socket
from collections.abc import Mapping

import serial

from uamflight.backends.mavsdk.framer import StreamFramer
from uamflight.backends.mavsdk.splitter import (
    AUTOPILOT_COMPID,
    AUTOPILOT_SYSID,
    DECODED_IDS,
    Decoder,
    SampleHandlers,
    SampleLink,
    SampleSplitter,
    SplitterStats,
    receive_all,
    send_to,
)
from uamflight.config.app import serial_address, udpin_address

READ_SIZE = 4096
MAX_PENDING_OUT = 1 << 16
REOPEN_S = 0.5


def crc_extra_table() -> Mapping[int, int]:
    """CRC_EXTRA of every message id pymavlink knows (all its dialects: PX4 speaks more than common)."""
    from pymavlink.dialects.v20 import all as dialect

    return {msgid: cls.crc_extra for msgid, cls in dialect.mavlink_map.items()}


class SerialSampleSplitter:
    def __init__(self, device: str, baud: int, handlers: SampleHandlers) -> None:
        self._device, self._baud = device, baud
        self._serial: serial.SerialBase | None = None
        self._fd = -1
        self._mavsdk: socket.socket | None = None
        self._mavsdk_addr: tuple[str, int] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._out = bytearray()
        self._writing = False
        self._reopen: asyncio.TimerHandle | None = None
        self.framer = StreamFramer(crc_extra_table())
        self.stats = SplitterStats()
        self._decoder = Decoder(handlers, self.stats)
        self.error: BaseException | None = None  # a handler's bug, for the owner's task to raise
        self.port_errors = 0
        self.out_dropped = 0

    def open(self, loop: asyncio.AbstractEventLoop) -> str:
        """Open the port and the loopback socket and start reading; the URL MAVSDK must connect with."""
        self._loop = loop
        self._open_port()
        mav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        mav.bind(("127.0.0.1", 0))
        mav.setblocking(False)
        self._mavsdk = mav
        loop.add_reader(mav.fileno(), self._from_mavsdk)
        return f"udpout://127.0.0.1:{mav.getsockname()[1]}"

    def _open_port(self) -> None:
        ser = serial.serial_for_url(self._device, baudrate=self._baud, timeout=0, write_timeout=0)
        self._serial, self._fd = ser, ser.fileno()
        os.set_blocking(self._fd, False)
        assert self._loop is not None
        self._loop.add_reader(self._fd, self._from_autopilot)

    def close(self) -> None:
        if self._reopen is not None:
            self._reopen.cancel()
            self._reopen = None
        self._close_port()
        if self._mavsdk is not None:
            if self._loop is not None and not self._loop.is_closed():
                self._loop.remove_reader(self._mavsdk.fileno())
            self._mavsdk.close()
            self._mavsdk = None

    def _close_port(self) -> None:
        if self._serial is None:
            return
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(self._fd)
            if self._writing:
                self._loop.remove_writer(self._fd)
        self._writing = False
        self._serial.close()
        self._serial, self._fd = None, -1

    def _port_failed(self) -> None:
        """The adapter gone: closed now, its path tried again every REOPEN_S."""
        self.port_errors += 1
        self._close_port()
        self._out.clear()
        if self._loop is not None and self._reopen is None:
            self._reopen = self._loop.call_later(REOPEN_S, self._try_reopen)

    def _try_reopen(self) -> None:
        self._reopen = None
        try:
            self._open_port()
        except (serial.SerialException, OSError, ValueError):
            assert self._loop is not None
            self._reopen = self._loop.call_later(REOPEN_S, self._try_reopen)

    def _from_autopilot(self) -> None:
        st = self.stats
        try:
            data = os.read(self._fd, READ_SIZE)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._port_failed()
            return
        if not data:  # end of file: the device went away
            self._port_failed()
            return
        st.datagrams_in += 1
        rest: list[bytes] = []
        for fr in self.framer.feed(data):
            if fr.msgid in DECODED_IDS and fr.sysid == AUTOPILOT_SYSID and fr.compid == AUTOPILOT_COMPID:
                forward, exc = self._decoder.take(fr.msgid, fr.payload)
                if exc is not None:
                    self.error = exc
                    return
                if forward:
                    rest.append(fr.raw)
            else:
                rest.append(fr.raw)
        if rest and self._mavsdk is not None and send_to(self._mavsdk, b"".join(rest), self._mavsdk_addr):
            st.forwarded_to_mavsdk += 1

    def send_to_autopilot(self, frame: bytes) -> bool:
        if self._serial is None or len(self._out) + len(frame) > MAX_PENDING_OUT:
            return False  # the port is away, or the line is behind: a setpoint is as good as lost
        self._out += frame
        self.stats.sent_by_app += 1
        self._flush()
        return True

    def _from_mavsdk(self) -> None:
        mav = self._mavsdk
        assert mav is not None
        for data, addr in receive_all(mav):
            self._mavsdk_addr = addr
            if self._serial is None:
                continue  # the port is away: lost, as on an unplugged line
            self._out += data
            self.stats.forwarded_to_autopilot += 1
        if len(self._out) > MAX_PENDING_OUT:
            drop = len(self._out) - MAX_PENDING_OUT
            self.out_dropped += drop
            del self._out[:drop]
        self._flush()

    def _flush(self) -> None:
        if self._serial is None or not self._out:
            return
        try:
            n = os.write(self._fd, self._out)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            self._port_failed()
            return
        del self._out[:n]
        assert self._loop is not None
        if self._out and not self._writing:
            self._loop.add_writer(self._fd, self._flush)
            self._writing = True
        elif not self._out and self._writing:
            self._loop.remove_writer(self._fd)
            self._writing = False


def sample_link(url: str, handlers: SampleHandlers) -> SampleLink | None:
    """The link the app owns for a udpin:// or serial:// url (None: MAVSDK's own, any other url)."""
    udp, line = udpin_address(url), serial_address(url)
    if udp is not None:
        return SampleSplitter(udp[0], udp[1], handlers)
    if line is not None:
        return SerialSampleSplitter(line[0], line[1], handlers)
    return None
