"""Faults of the companion computer, injected into a wire-level run (`uamflight campaign`, issue #21).

The wire run (`uamflight_sim.wire.run`) flies the drone's own code path: the app in this process, the
world in a child. These faults hit what the app runs on, not the world's physics: its event loop, its
cores, its log partition, its MAVLink link and its USB servo adapter. Each starts a set time after a
mission phase begins (the app's phase, as the mission reports it), so a campaign file says "0.3 s stall,
5 s into probing" and the run finds the moment itself.

`Injector.run` is one task beside the flight (the wire run's TaskGroup) and records what it did, on the
app's loop clock; the wire run shifts the times to sim time for the summary (`companion`).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import resource
import sys
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field

from uamflight.config.base import Strict
from uamflight.mission.result import PhaseName

WRITER_MODULE = "uamflight.telemetry.log_writer"
# CPU hog processes are this process's children: killed at the end of their time, and at the latest
# when the run ends (the injector's task is cancelled, its finally kills them).
_HOG_CODE = "while True: pass"


class _Timed(Strict):
    phase: PhaseName = Field(default="probe", description="the mission phase whose start starts the clock")
    after_s: float = Field(default=5.0, ge=0.0, le=600.0, description="delay after the phase begins [s]")


class LoopStall(_Timed):
    """The app's event loop blocked (a slow SD card under a synchronous write, a long GC pause)."""

    kind: Literal["loop_stall"] = "loop_stall"
    duration_s: float = Field(gt=0.0, le=10.0, description="how long the loop is blocked [s]")


class CpuHog(_Timed):
    """Busy processes at nice 0, one per core (or `processes`), for `duration_s`."""

    kind: Literal["cpu_hog"] = "cpu_hog"
    duration_s: float = Field(gt=0.0, le=600.0, description="how long the hogs run [s]")
    processes: int | None = Field(default=None, ge=1, le=64, description="hog processes (None: one a core)")


class LogFull(_Timed):
    """The log partition is full: before the flight (the log file is /dev/full) or during it (the log
    writer's file-size limit set to what it has written, so its next write fails with EFBIG)."""

    kind: Literal["log_full"] = "log_full"
    when: Literal["before", "during"] = Field(description="full from the start, or from phase + after_s")


class MavlinkLoss(Strict):
    """Every MAVLink datagram lost with this probability, both ways, from the start (a flaky radio)."""

    kind: Literal["mavlink_loss"] = "mavlink_loss"
    rate: float = Field(gt=0.0, le=0.5, description="loss probability per datagram, each way")


class MavlinkOutage(_Timed):
    """No MAVLink either way for `duration_s` (a cable or radio gone, then back)."""

    kind: Literal["mavlink_outage"] = "mavlink_outage"
    duration_s: float = Field(gt=0.0, le=60.0, description="outage length [s]")


class ServoUnplug(_Timed):
    """The USB servo adapter unplugged and plugged back `duration_s` later (a new tty behind the same
    udev symlink). The servos keep power and their registers, as on the vehicle."""

    kind: Literal["servo_unplug"] = "servo_unplug"
    duration_s: float = Field(gt=0.0, le=60.0, description="time unplugged [s]")


class AutopilotReboot(_Timed):
    """The flight controller restarts (a brown-out, a watchdog reset, a `reboot` typed on its console):
    silent and without outputs for `down_s` (the vehicle falls), then a new boot: disarmed, its clocks and
    sequence numbers from zero, its streams at their default rates (uamflight_sim/wire/mavlink/boot.py)."""

    kind: Literal["autopilot_reboot"] = "autopilot_reboot"
    down_s: float = Field(default=3.0, gt=0.0, le=60.0, description="down to new boot [s]")


class CommandFlood(_Timed):
    """Forged, unsigned and malformed command queries on Zenoh (`uamflight_sim.wire.flood`, its own
    process), paced at `rate_hz` for `duration_s`; the run's telemetry is on, on a loopback endpoint."""

    kind: Literal["command_flood"] = "command_flood"
    rate_hz: float = Field(default=10_000.0, gt=0.0, le=50_000.0, description="queries per second")
    duration_s: float = Field(default=20.0, gt=0.0, le=600.0, description="flood length [s]")
    oversized: bool = Field(default=True, description="every fourth payload over the command size limit")


_TimedFault = LoopStall | CpuHog | LogFull | MavlinkOutage | ServoUnplug | AutopilotReboot | CommandFlood
CompanionFault = Annotated[
    LoopStall | CpuHog | LogFull | MavlinkLoss | MavlinkOutage | ServoUnplug | AutopilotReboot | CommandFlood,
    Field(discriminator="kind"),
]


@dataclass
class Injected:
    """One fault as it happened, on the app's loop clock [s] (the wire run shifts it to sim time)."""

    kind: str
    start_s: float
    end_s: float | None = None
    note: str = ""


class World:
    """What the injector asks of the world process (`uamflight_sim.wire.process.BridgeProcess.request`)."""

    def __init__(
        self,
        request: Callable[..., Awaitable[Any]],
        servo_link: Path | None,
        zenoh: tuple[str, str] | None = None,
    ) -> None:
        self.request = request
        self.servo_link = servo_link  # the app's servo port: a symlink to the world's current pty
        self.zenoh = zenoh  # (endpoint, key prefix) of the app's telemetry, for a command flood

    async def unplug(self) -> None:
        await self.request("servo_unplug")

    async def plug(self) -> str:
        pty = str(await self.request("servo_plug"))
        if self.servo_link is not None:
            point_link(self.servo_link, pty)
        return pty


def point_link(link: Path, target: str) -> None:
    """Make `link` a symlink to `target`, atomically (udev's symlink to a replugged adapter's new tty)."""
    tmp = link.with_name(link.name + ".new")
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(target)
    tmp.replace(link)


def writer_pids() -> list[int]:
    """This process's flight-log writer children (`uamflight.telemetry.log_writer`), from /proc."""
    pids: list[int] = []
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        with contextlib.suppress(OSError):
            for pid in (task / "children").read_text().split():
                with contextlib.suppress(OSError):
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                    if WRITER_MODULE.encode() in cmd:
                        pids.append(int(pid))
    return pids


@dataclass
class Injector:
    """Runs a run's faults at their moments; `on_phase` is the mission's phase hook (loop clock times)."""

    faults: list[CompanionFault]
    world: World
    done: list[Injected] = field(default_factory=list)
    _phases: dict[str, asyncio.Event] = field(default_factory=dict)
    _phase_t: dict[str, float] = field(default_factory=dict)

    def on_phase(self, name: str, t_s: float) -> None:
        self._phase_t.setdefault(name, t_s)
        self._event(name).set()

    def _event(self, name: str) -> asyncio.Event:
        return self._phases.setdefault(name, asyncio.Event())

    async def run(self) -> None:
        """Every timed fault at its moment, in parallel; cancelled when the flight ends."""
        async with asyncio.TaskGroup() as tg:
            for i, f in enumerate(self.faults):
                if isinstance(f, MavlinkLoss):
                    continue  # set before the flight (`before_flight`)
                if isinstance(f, LogFull) and f.when == "before":
                    continue
                tg.create_task(self._one(f), name=f"companion-fault-{i}-{f.kind}")

    async def before_flight(self) -> None:
        """Faults present from the start: the world's MAVLink loss."""
        loop = asyncio.get_running_loop()
        for f in self.faults:
            if isinstance(f, MavlinkLoss):
                await self.world.request("loss", rate=f.rate)
                self.done.append(Injected(f.kind, loop.time(), None, f"{f.rate:.0%} each way"))

    async def _one(self, f: _TimedFault) -> None:
        await self._event(f.phase).wait()
        loop = asyncio.get_running_loop()
        await asyncio.sleep(max(0.0, self._phase_t[f.phase] + f.after_s - loop.time()))
        rec = Injected(f.kind, loop.time())
        self.done.append(rec)
        if isinstance(f, LoopStall):
            time.sleep(f.duration_s)  # noqa: ASYNC251 -- the fault: the loop blocked on purpose
        elif isinstance(f, CpuHog):
            rec.note = await _hog(f)
        elif isinstance(f, LogFull):
            rec.note = _cap_log_writer()
        elif isinstance(f, CommandFlood):
            rec.note = await _flood(f, self.world.zenoh)
        elif isinstance(f, AutopilotReboot):
            await self.world.request("reboot", down_s=f.down_s)
            await asyncio.sleep(f.down_s)
            rec.note = f"back after {f.down_s:g} s"
        elif isinstance(f, MavlinkOutage):
            await self.world.request("link", up=False)
            try:
                await asyncio.sleep(f.duration_s)
            finally:
                await self.world.request("link", up=True)
        else:
            await self.world.unplug()
            await asyncio.sleep(f.duration_s)
            rec.note = f"replugged on {await self.world.plug()}"
        rec.end_s = loop.time()


async def _hog(f: CpuHog) -> str:
    n = f.processes or os.cpu_count() or 1
    procs = [await asyncio.create_subprocess_exec(sys.executable, "-c", _HOG_CODE) for _ in range(n)]
    try:
        await asyncio.sleep(f.duration_s)
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                p.kill()
        for p in procs:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(5.0):
                    await p.wait()
    return f"{n} busy processes"


async def _flood(f: CommandFlood, zenoh: tuple[str, str] | None) -> str:
    """The flood's process, to its end; its JSON report line (sent, replies, refused, seconds)."""
    if zenoh is None:
        raise ValueError("a command flood needs the run's telemetry (World.zenoh)")
    args = [
        "--connect",
        zenoh[0],
        "--prefix",
        zenoh[1],
        "--rate",
        str(f.rate_hz),
        "--duration",
        str(f.duration_s),
    ]
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "uamflight_sim.wire.flood", *args, *(["--oversized"] if f.oversized else []),
        stdout=asyncio.subprocess.PIPE,
    )  # fmt: skip
    try:
        async with asyncio.timeout(f.duration_s + 30.0):
            out, _ = await proc.communicate()
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    return out.decode().strip().splitlines()[-1] if out.strip() else f"flood exited {proc.returncode}"


def _cap_log_writer() -> str:
    """The log writer's file-size limit set to what it has written: its next write gets EFBIG."""
    pids = writer_pids()
    for pid in pids:
        fd_dir = Path(f"/proc/{pid}/fd")
        size = max((p.stat().st_size for p in fd_dir.iterdir() if _is_mcap(p)), default=0)
        resource.prlimit(pid, resource.RLIMIT_FSIZE, (size, size))
    return f"writer {pids} capped" if pids else "no log writer running"


def _is_mcap(p: Path) -> bool:
    with contextlib.suppress(OSError):
        return os.readlink(p).endswith(".mcap")
    return False


# --- instruments beside the faults (the soak) ------------------------------------------------------
@dataclass(frozen=True)
class Sample:
    t_s: float  # loop time since the sampler started [s]
    rss_mb: float
    fds: int
    threads: int
    tasks: int


def sample(t_s: float) -> Sample:
    """This process now (Linux /proc)."""
    rss_kb, threads = 0, 0
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            rss_kb = int(line.split()[1])
        elif line.startswith("Threads:"):
            threads = int(line.split()[1])
    fds = len(os.listdir("/proc/self/fd"))
    return Sample(t_s, rss_kb / 1024.0, fds, threads, len(asyncio.all_tasks()))


@dataclass
class Watch:
    """Samples every `every_s` on the loop until cancelled; `on_sample` sees each one."""

    every_s: float
    samples: list[Sample]
    on_sample: Callable[[Sample], None] | None = None

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        while True:
            s = sample(loop.time() - t0)
            self.samples.append(s)
            if self.on_sample is not None:
                self.on_sample(s)
            await asyncio.sleep(self.every_s)
