"""Wire-level SITL: the PyBullet world as a PX4-like MAVLink autopilot on UDP and six servos on a pty.

This process is the *world*: it steps uamflight_sim.system.SimulatedSystem (physics, the PX4-like autopilot,
the servo
model) paced by the wall clock, serves MAVLink through uamflight_sim.wire.mavlink.link.Px4Link (datagrams to
the app's
`udpin://...:port`, as PX4 SITL sends to 14540) and runs the Feetech emulator on a pseudo-terminal,
driven by the simulated joints: present position/speed/load come from the simulated servos, goal
positions and torque enable written by the driver go into them. The app on the other side uses the
real MAVSDK and serial drivers and the RealClock, exactly the code path of the drone.

Pacing: sim time follows the wall clock; when the process falls behind (a loaded machine) it steps
faster to catch up, and past MAX_LAG_S it lets sim time slip instead (recorded as `slip_s`), so the
physics never bursts seconds at once. Sensor timestamps are sim time (the autopilot's boot time).

Standalone: `python -m uamflight_sim.wire.server --slope 20.6 --port 14540` prints one JSON line
{"event": "ready", "pty": ..., "port": ...}. With `--control`, JSON commands on stdin (one per line:
status, link, loss, reboot, servo_unplug, servo_plug, truth, stop) get one JSON reply line each on
stdout; `stop` (or stdin EOF) ends the run with the ground truth. Embedded: `MavlinkBridge(...)`,
`start()`, `serve()` in a thread, `call(fn)`.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import json
import math
import queue
import select
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeVar

from pymavlink.dialects.v20 import common as mav

from uamflight.backends.feetech import registers as regs
from uamflight.backends.feetech.emulator import FeetechEmulator
from uamflight.config import CONFIG_DIR, load_vehicle
from uamflight.config.vehicle import ARM_SIDES, VehicleConfig
from uamflight.heap import settle_heap
from uamflight_sim.physics.servos import ARM_OFFSET, DEFAULT_SPEC, SERVO_SPECS
from uamflight_sim.scenario import Scenario, load_scenario
from uamflight_sim.system import SimulatedSystem
from uamflight_sim.wire.mavlink.link import FORCE_MAGIC, Px4Link

T = TypeVar("T")
RAD_PER_STEP = 2.0 * math.pi / regs.STEPS_PER_REV
MAX_LAG_S = 0.2  # behind by more than this: sim time slips rather than bursting to catch up
MAX_STEPS_PER_POLL = 4  # physics steps between socket polls (keeps command latency ~ms)
TRUTH_PERIOD_S = 0.005  # ground-truth contact sampling, as uamflight_sim.inprocess.run does
PATH_PERIOD_S = 0.02
_TORQUE_ENABLE = regs.TORQUE_ENABLE.address


class _Joint:
    __slots__ = ("direction", "id", "offset", "ratio")

    def __init__(self, servo_id: int, ratio: float, direction: float, offset: float) -> None:
        self.id, self.ratio, self.direction, self.offset = servo_id, ratio, direction, offset


class MavlinkBridge:
    def __init__(
        self,
        vehicle: VehicleConfig,
        scenario: Scenario,
        port: int,
        host: str = "127.0.0.1",
        seed: int | None = None,
        servo_bus: bool = True,
    ) -> None:
        self.vehicle, self.scenario = vehicle, scenario
        self.core = SimulatedSystem(vehicle, scenario, seed=seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))  # our own source port, like PX4 SITL's 14580
        self.sock.setblocking(False)
        self.link = Px4Link(self.core, self.sock, (host, port))
        self.port = port
        self._joints: list[_Joint] = []
        specs = []
        for side in ARM_SIDES:  # joint order: ARM_OFFSET's
            for s in vehicle.arms[side].servos:
                self._joints.append(_Joint(s.id, s.gear_ratio, float(s.direction), s.offset_rad))
                specs.append(SERVO_SPECS.get(s.model, DEFAULT_SPEC))
        self._stall_a = [sp.stall_current_a for sp in specs]
        models = {s.id: regs.MODEL_NUMBERS[s.model] for side in ARM_SIDES for s in vehicle.arms[side].servos}
        self.emu = FeetechEmulator([j.id for j in self._joints], models) if servo_bus else None
        self._goals: list[tuple[tuple[int, int], ...] | None] = [None, None]
        self._torque = [0, 0]
        self.onsets: dict[str, list[float]] = {"right": [], "left": []}
        self._touching = {"right": False, "left": False}
        self.path_t: list[float] = []
        self.path_pos: list[tuple[float, float, float]] = []
        self._calls: queue.SimpleQueue[tuple[Callable[[], Any], concurrent.futures.Future[Any]]] = (
            queue.SimpleQueue()
        )
        self._stop = threading.Event()
        self.slip_s = 0.0
        self.max_lag_s = 0.0
        self.pty = ""

    # --- lifecycle ------------------------------------------------------------------------------------
    def start(self) -> str:
        """Open the servo pty and publish the resting state once; returns the pty path ('' without bus)."""
        if self.emu is not None:
            # Served from the world's own loop, not a thread: the physics loop holds the GIL most of the
            # time and a thread beside it was starved for up to 0.84 s on a busy machine (emulator.py).
            self.pty = self.emu.start(threaded=False)
        self._dispatch_step()  # step 0: present positions on the bus before the driver opens it
        return self.pty

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        if self.emu is not None:
            self.emu.stop()
        self.sock.close()
        self.core.close()

    def call(self, fn: Callable[[], T], timeout_s: float = 5.0) -> T:
        """Run `fn` in the world's thread between two physics steps (thread-safe) and return its result."""
        fut: concurrent.futures.Future[T] = concurrent.futures.Future()
        self._calls.put((fn, fut))
        return fut.result(timeout_s)

    # --- the loop -------------------------------------------------------------------------------------
    def serve(self, until_stopped: bool = False) -> None:
        """Run in real time until stop() or (unless `until_stopped`) the scenario's max sim time."""
        core, dt = self.core, self.core.dt_s
        k_max = math.inf if until_stopped else round(self.scenario.max_sim_time_s / dt)
        settle_heap()  # a full collection of PyBullet's world stalled it 29 ms (uamflight.heap)
        t0 = time.perf_counter() - core.k * dt
        while not self._stop.is_set() and core.k < k_max:
            now = time.perf_counter()
            target_k = math.floor((now - t0) / dt)
            lag_s = (target_k - core.k) * dt
            self.max_lag_s = max(self.max_lag_s, lag_s)
            if lag_s > MAX_LAG_S:
                slip = lag_s - MAX_LAG_S
                t0 += slip
                self.slip_s += slip
                target_k = math.floor((now - t0) / dt)
            for _ in range(MAX_STEPS_PER_POLL):
                if core.k >= target_k:
                    break
                self._dispatch_step()
            self.link.periodic()
            self._receive()
            due_s = self._pump_servos()
            self._run_calls()
            wait = t0 + (core.k + 1) * dt - time.perf_counter()
            if due_s is not None:
                wait = min(wait, due_s)
            if wait > 0:
                fds = [self.sock.fileno()]
                if self.emu is not None and self.emu.fileno() >= 0:
                    fds.append(self.emu.fileno())  # a servo request wakes the loop at once
                select.select(fds, [], [], wait)
        self._run_calls()

    def _pump_servos(self) -> float | None:
        return self.emu.pump() if self.emu is not None else None

    def _dispatch_step(self) -> None:
        core, link = self.core, self.link
        k = core.k
        core.step()
        if core.out_gyro:
            for t, x, y, z in core.out_gyro:
                link.on_gyro(t, (x, y, z))
            core.out_gyro.clear()
        if core.out_motors:
            for t, u in core.out_motors:
                link.on_motors(t, u)
            core.out_motors.clear()
        if core.out_arms:
            for _, q, qd, cur in core.out_arms:
                self._servo_bus(q, qd, cur)
            core.out_arms.clear()
        if k % round(TRUTH_PERIOD_S / core.dt_s) == 0:
            self._sample_truth(core.t_s, record_path=k % round(PATH_PERIOD_S / core.dt_s) == 0)

    def _receive(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # ICMP port unreachable on loopback before the app binds: nothing to read
            self.link.receive(data)

    def _run_calls(self) -> None:
        while True:
            try:
                fn, fut = self._calls.get_nowait()
            except queue.Empty:
                return
            try:
                fut.set_result(fn())
            except Exception as exc:  # a bad control request must not stop the world
                fut.set_exception(exc)

    # --- servos ---------------------------------------------------------------------------------------
    def _servo_bus(self, q: list[float], qd: list[float], cur: list[float]) -> None:
        emu = self.emu
        if emu is None:
            return
        for j, jt in enumerate(self._joints):
            scale = jt.direction * jt.ratio / RAD_PER_STEP
            # The servo reports load and current in its own sense of rotation; the driver turns them back
            # into the joint's (the in-process adapter's JointState.current_a).
            load = round(1000.0 * max(-1.0, min(1.0, jt.direction * cur[j] / self._stall_a[j])))
            # Present_Current in its register's unit (6.5 mA).
            amps = round(jt.direction * cur[j] / regs.CURRENT_A_PER_COUNT)
            pos = round(regs.CENTER_STEPS + (q[j] - jt.offset) * scale)
            emu.set_present(jt.id, pos, qd[j] * scale, load, amps)
        with emu.lock:
            raw = [(emu.servo(jt.id).goal(), emu.servo(jt.id).mem[_TORQUE_ENABLE]) for jt in self._joints]
        servos = self.core.servos
        for arm, side in enumerate(ARM_SIDES):
            first = ARM_OFFSET[side]
            torque = min(raw[first + i][1] for i in range(3))
            if torque != self._torque[arm]:
                self._torque[arm] = torque
                servos.set_enabled(first, bool(torque))
                self._goals[arm] = None
            if not torque:
                continue
            goals = tuple(raw[first + i][0] for i in range(3))
            if goals == self._goals[arm]:
                continue
            self._goals[arm] = goals
            joints = self._joints[first : first + 3]
            qs = tuple(
                jt.offset + jt.direction * (g[0] - regs.CENTER_STEPS) * RAD_PER_STEP / jt.ratio
                for jt, g in zip(joints, goals, strict=True)
            )
            # Goal_Speed 0 is "as fast as you can": the sim servo's own limit then applies.
            speed = max(
                (g[1] * RAD_PER_STEP / jt.ratio if g[1] else math.inf)
                for jt, g in zip(joints, goals, strict=True)
            )
            servos.command(first, (qs[0], qs[1], qs[2]), speed)

    # --- ground truth ---------------------------------------------------------------------------------
    def _sample_truth(self, t_s: float, record_path: bool) -> None:
        w = self.core.world
        names = {w.link_name.get(i, "") for i in w.touching_roof()}
        for side in ("right", "left"):
            now = any(n.startswith(side) for n in names)
            if now and not self._touching[side]:
                self.onsets[side].append(t_s)
            self._touching[side] = now
        if record_path:
            self.core.read_state(full=True)
            self.path_t.append(t_s)
            self.path_pos.append(self.core.true_pos)

    def status(self) -> dict[str, Any]:
        ap, rec = self.core.ap, self.link.rec
        return {
            "t_s": self.core.t_s,
            "mode": ap.mode,
            "armed": ap.armed,
            "landed": ap.landed,
            "failsafe_latched": self.link.failsafe_latched,
            "link_up": self.link.out.up,
            "reboots": [list(r) for r in self.link.boots.reboots],
            "boot_s": self.link.boots.boot_s,  # sim time of the last boot: its messages' zero
            "datagrams_lost": self.link.out.lost,
            "setpoints": rec.setpoints,
            "last_setpoint_s": rec.last_setpoint_s if math.isfinite(rec.last_setpoint_s) else None,
            "setpoint_gap_max_s": rec.setpoint_gap_max_s,
            "setpoint_gap_max_end_s": rec.setpoint_gap_max_end_s,
            "commands": [[t, c, list(p)] for t, c, p in rec.commands],
            "offboard_requests": [list(r) for r in rec.offboard_requests],
            "arm_force_commands": sum(
                1 for _, c, p in rec.commands if c == mav.MAV_CMD_COMPONENT_ARM_DISARM and p[1] == FORCE_MAGIC
            ),
            "intervals_us": {str(k): v for k, v in rec.intervals_us.items()},
            "sent": {str(k): v for k, v in rec.sent_count.items()},
            "received": rec.received,
            "pos_ned_m": list(ap.pos),
            "slip_s": self.slip_s,
            "max_lag_s": self.max_lag_s,
            "servo_bus": asdict(self.emu.timing) if self.emu is not None else None,
        }

    def truth(self) -> dict[str, Any]:
        c = self.core
        c.read_state(full=True)
        return {
            "t_s": c.t_s,
            "pos_ned_m": list(c.true_pos),
            "q_wxyz": list(c.true_q),
            "vel_ned_m_s": list(c.true_vel),
            "roof": asdict(c.world.roof_plane),
            "onsets": self.onsets,
            "first_contact_s": dict(c.first_contact_s),
            "path": {"t_s": self.path_t, "pos_ned_m": self.path_pos},
            "status": self.status(),
        }

    def set_link(self, up: bool) -> dict[str, Any]:
        self.link.out.up = up and not self.link.boots.down  # a rebooting autopilot stays silent
        return {"link_up": self.link.out.up}

    def reboot(self, down_s: float) -> dict[str, Any]:
        """The autopilot restarts now, in flight too (wire/mavlink/boot.py), and is back after down_s."""
        self.link.begin_reboot(down_s)
        return {"back_at_s": self.link.boots.down_until_s}

    def set_loss(self, rate: float) -> dict[str, Any]:
        if not 0.0 <= rate < 1.0:
            raise ValueError(f"loss rate {rate} is not in [0, 1)")
        self.link.out.loss_rate = rate
        self.link.out.reseed(self.scenario.seed)
        return {"loss_rate": rate}

    def servo_unplug(self) -> str:
        """The USB adapter pulled: the pty is gone (the driver's reads and writes fail); the servos keep
        power, their registers and their last goals."""
        if self.emu is None:
            raise ValueError("no servo bus")
        self.emu.stop()
        self.pty = ""
        return self.pty

    def servo_plug(self) -> str:
        """The adapter back: a new pty (a new /dev/ttyUSBn; the app's port is the symlink to it)."""
        if self.emu is None:
            raise ValueError("no servo bus")
        if not self.pty:
            self.pty = self.emu.start(threaded=False)
        return self.pty


# --- the standalone process ----------------------------------------------------------------------------
def _control(bridge: MavlinkBridge, out_lock: threading.Lock) -> None:
    """stdin JSON commands -> replies on stdout; EOF (the parent went away) stops the world."""
    handlers: dict[str, Callable[[dict[str, Any]], Callable[[], Any]]] = {
        "status": lambda _: bridge.status,
        "truth": lambda _: bridge.truth,
        "link": lambda req: lambda: bridge.set_link(bool(req.get("up", True))),
        "loss": lambda req: lambda: bridge.set_loss(float(req.get("rate", 0.0))),
        "reboot": lambda req: lambda: bridge.reboot(float(req.get("down_s", 3.0))),
        "servo_unplug": lambda _: bridge.servo_unplug,
        "servo_plug": lambda _: bridge.servo_plug,
    }
    for line in sys.stdin:
        try:
            req = json.loads(line)
            cmd = req["cmd"]
        except (ValueError, KeyError, TypeError):
            reply: dict[str, Any] = {"error": f"bad request {line.strip()!r}"}
        else:
            if cmd == "stop":
                break
            try:
                reply = {"reply": cmd, "data": bridge.call(handlers[cmd](req))}
            except KeyError:
                reply = {"error": f"unknown command {cmd!r}"}
            except Exception as exc:
                reply = {"error": f"{cmd}: {exc}"}
        with out_lock:
            print(json.dumps(reply), flush=True)
    bridge.stop()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uamflight_sim.wire.server", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--scenario", help="scenario YAML or a name in sim/scenarios/")
    parser.add_argument("--slope", type=float, help="roof incline [deg] (default scenario otherwise)")
    parser.add_argument("--roof-heading", type=float, help="roof downhill heading [deg]")
    parser.add_argument("--seed", type=int, help="noise seed")
    parser.add_argument("--port", type=int, default=14540, help="the app's MAVLink UDP port (udpin there)")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--vehicle", type=Path, default=CONFIG_DIR / "vehicle.yaml")
    parser.add_argument("--no-servo-bus", action="store_true", help="no pty (MAVLink only)")
    parser.add_argument("--control", action="store_true", help="JSON commands on stdin, replies on stdout")
    args = parser.parse_args(argv)
    if args.scenario is not None:
        sc = load_scenario(args.scenario)
    elif args.slope is not None or args.roof_heading is not None:
        sc = Scenario.from_slope(
            args.slope if args.slope is not None else 20.6,
            args.roof_heading if args.roof_heading is not None else 90.0,
        )
    else:
        sc = Scenario()
    if args.seed is not None:
        sc = sc.model_copy(update={"seed": args.seed})
    sys.setswitchinterval(0.0005)  # the emulator thread must answer the bus within a few ms
    bridge = MavlinkBridge(
        load_vehicle(args.vehicle), sc, args.port, args.host, servo_bus=not args.no_servo_bus
    )
    out_lock = threading.Lock()
    signal.signal(signal.SIGTERM, lambda *_: bridge.stop())
    try:
        pty = bridge.start()
        with out_lock:
            print(
                json.dumps(
                    {
                        "event": "ready",
                        "pty": pty,
                        "port": args.port,
                        "scenario": sc.name,
                        "roof": asdict(bridge.core.world.roof_plane),  # the flight log's true roof (SITL)
                    }
                ),
                flush=True,
            )
        print(f"mavlink_bridge: MAVLink to udp {args.host}:{args.port}, servo bus on {pty}", file=sys.stderr)
        if args.control:
            threading.Thread(target=_control, args=(bridge, out_lock), daemon=True, name="control").start()
        with contextlib.suppress(KeyboardInterrupt):
            bridge.serve()
        with out_lock:
            print(json.dumps({"event": "end", "truth": bridge.truth()}), flush=True)
    finally:
        bridge.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
