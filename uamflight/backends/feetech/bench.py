"""`uamflight bench servo`: full-state cycle rate of the driver against the emulator over a real pty.

A cycle is what `FeetechArms` does at its cycle rate: one SYNC_READ of addresses 56-70 from six servos
(14 B out, 126 B back) and one SYNC_WRITE of goal position/time/speed (50 B). A pty has no baud timing,
so the cycle rate measures software only; the 1 Mbaud wire time of the same bytes is computed.

The emulator runs in its own process, so this process's CPU time (`time.process_time`) is the driver's
software cost alone (codec, asyncio, syscalls); the emulator's CPU time is read from /proc.
`overhead_fraction_of_wire` = driver CPU time per cycle / wire time per cycle at 1 Mbaud.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from uamflight.backends.feetech import codec
from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.bus import BITS_PER_BYTE, FeetechBus

IDS = (11, 32, 13, 1, 2, 3)
WIRE_BAUD = 1_000_000
TARGET_CYCLES_PER_S = 400.0
TARGET_OVERHEAD_FRACTION = 0.10


def _start_emulator() -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uamflight.backends.feetech.emulator", "--ids", ",".join(map(str, IDS))],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], 10.0)
    path = proc.stdout.readline().strip() if ready else ""
    if not path:
        proc.kill()
        raise RuntimeError("the emulator subprocess did not print its pty path")
    return proc, path


def _proc_cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _codec_cost_s(n: int) -> float:
    """Driver-side pure codec work of one cycle (build both frames, parse and decode six replies)."""
    replies = b"".join(codec.status(i, 0, bytes(range(15))) for i in IDS)
    goals = {i: codec.encode_goal(2048, 100) for i in IDS}
    t0 = time.perf_counter()
    for _ in range(n):
        codec.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, IDS)
        codec.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
        for p in codec.StreamParser().feed(replies):
            if isinstance(p, codec.Packet):
                codec.decode_feedback(p.params)
    return (time.perf_counter() - t0) / n


async def _cycles(path: str, n_cycles: int, emu_pid: int) -> dict[str, Any]:
    goals = {i: codec.encode_goal(2048 + k, 500) for k, i in enumerate(IDS)}
    async with FeetechBus(path, WIRE_BAUD, retries=2) as bus:
        for _ in range(200):  # warm-up: page in, let the emulator settle
            await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, IDS)
            await bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
        stats0 = bus.stats.as_dict()
        emu0 = _proc_cpu_s(emu_pid)
        cpu0, t0 = time.process_time(), time.perf_counter()
        for _ in range(n_cycles):
            await bus.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, IDS)
            await bus.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
        wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - cpu0
        emu1 = _proc_cpu_s(emu_pid)
        stats = {k: v - stats0[k] for k, v in bus.stats.as_dict().items()}
    tx_bytes = len(codec.sync_read(regs.FEEDBACK_ADDRESS, regs.FEEDBACK_LENGTH, IDS)) + len(
        codec.sync_write(regs.GOAL_ADDRESS, regs.GOAL_LENGTH, goals)
    )
    rx_bytes = len(IDS) * codec.status_size(regs.FEEDBACK_LENGTH)
    wire_s = (tx_bytes + rx_bytes) * BITS_PER_BYTE / WIRE_BAUD
    driver_cpu_per_cycle_s = cpu_s / n_cycles
    emu_cpu = None if emu0 is None or emu1 is None else (emu1 - emu0) / n_cycles
    return {
        "cycles": n_cycles,
        "cycles_per_s": n_cycles / wall_s,
        "wall_us_per_cycle": wall_s / n_cycles * 1e6,
        "driver_cpu_us_per_cycle": driver_cpu_per_cycle_s * 1e6,
        "driver_cpu_us_per_transaction": driver_cpu_per_cycle_s / 2 * 1e6,
        "emulator_cpu_us_per_cycle": None if emu_cpu is None else emu_cpu * 1e6,
        "codec_us_per_cycle": _codec_cost_s(2000) * 1e6,
        "bytes_per_cycle": tx_bytes + rx_bytes,
        "wire_us_per_cycle_1mbaud": wire_s * 1e6,
        "wire_limited_cycles_per_s": 1.0 / wire_s,
        "overhead_fraction_of_wire": driver_cpu_per_cycle_s / wire_s,
        "bus_stats": stats,
    }


def run_bench(args: argparse.Namespace) -> int:
    n_cycles = 1000 if getattr(args, "quick", False) else 5000
    proc, path = _start_emulator()
    try:
        result = asyncio.run(_cycles(path, n_cycles, proc.pid))
    finally:
        proc.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=5)
    result["targets"] = {
        "cycles_per_s>=400": result["cycles_per_s"] >= TARGET_CYCLES_PER_S,
        "overhead_fraction_of_wire<=0.10": result["overhead_fraction_of_wire"] <= TARGET_OVERHEAD_FRACTION,
    }
    if getattr(args, "json", False):
        print(json.dumps(result))
        return 0
    print(f"servo bus bench: {n_cycles} cycles (SYNC_READ 6 x 15 B + SYNC_WRITE 6 x 6 B) over a pty")
    for key in (
        "cycles_per_s",
        "wall_us_per_cycle",
        "driver_cpu_us_per_cycle",
        "driver_cpu_us_per_transaction",
        "emulator_cpu_us_per_cycle",
        "codec_us_per_cycle",
        "wire_us_per_cycle_1mbaud",
        "wire_limited_cycles_per_s",
        "overhead_fraction_of_wire",
    ):
        value = result[key]
        print(f"  {key:<32} {'n/a' if value is None else f'{value:,.3f}'}")
    print(f"  bus stats: {result['bus_stats']}")
    for name, ok in result["targets"].items():
        print(f"  target {name}: {'met' if ok else 'NOT met'}")
    return 0
