"""A USB-serial telemetry radio: the wire world's MAVLink datagrams out as bytes on a pseudo-terminal, and
the bytes written on it back to the world as datagrams of whole frames.

The world sends to the app's udpin address (127.0.0.1:port); the relay binds it instead, so the app reads
a serial line (`serial://<pty>:921600`) through the real serial stack, as on the drone (TELEM2 on a UART).
In a thread (`SerialRelay(port).start()`: tests, whose event loops come and go) or as its own process
(`python -m uamflight_sim.wire.serial_relay --port P`: prints {"pty": ...} and relays until SIGTERM), so
that its cost is not the app's.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import signal
import socket
import sys
import threading
import tty
from collections.abc import Sequence

from uamflight.backends.mavsdk.framer import StreamFramer
from uamflight.backends.mavsdk.serial_link import crc_extra_table


class SerialRelay:
    def __init__(self, port: int) -> None:
        self._port = port
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self._sock: socket.socket | None = None
        self.path = ""
        self.bytes_to_app = 0
        self.frames_to_world = 0

    def start(self) -> str:
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", self._port))
        self._sock = sock
        self._thread = threading.Thread(target=self._run, name="serial-relay", daemon=True)
        self._thread.start()
        return self.path

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        if self._sock is not None:
            self._sock.close()

    def _run(self) -> None:
        sock, master = self._sock, self._master
        assert sock is not None
        framer = StreamFramer(crc_extra_table())
        world: tuple[str, int] | None = None
        while not self._stop.is_set():
            ready, _, _ = select.select([sock.fileno(), master], [], [], 0.05)
            if sock.fileno() in ready:
                data, world = sock.recvfrom(65_535)
                os.write(master, data)  # blocks only if the app stopped reading: then the world waits
                self.bytes_to_app += len(data)
            if master in ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:
                    return
                frames = framer.feed(chunk)
                if frames and world is not None:
                    sock.sendto(b"".join(f.raw for f in frames), world)
                    self.frames_to_world += len(frames)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m uamflight_sim.wire.serial_relay", description=__doc__.splitlines()[0]
    )
    ap.add_argument(
        "--port", type=int, required=True, help="the UDP port the world sends to (the app's udpin)"
    )
    args = ap.parse_args(argv)
    relay = SerialRelay(args.port)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    print(json.dumps({"pty": relay.start()}), flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        done.wait()
    relay.stop()
    print(
        json.dumps({"bytes_to_app": relay.bytes_to_app, "frames_to_world": relay.frames_to_world}), flush=True
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
