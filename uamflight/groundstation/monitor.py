"""`uamflight monitor`: a live terminal view of one vehicle, with abort / confirm keys.

The screen is a pure function of a `StoreSnapshot` (`render`), and the keys are a pure state machine
(`handle_key`), so both are tested without a terminal; `run_monitor` only wires them to rich's `Live`, the
ground-station client and stdin. Commands need a two-key confirmation: `a` then `y` aborts, `c` then `y`
confirms the landing; any other key cancels. `q` quits.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from rich.console import Group, RenderableType
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from uamflight.telemetry.ground import GroundStation, GroundStationConfig, StoreSnapshot
from uamflight.telemetry.messages import CommandRequest

if TYPE_CHECKING:
    from uamflight.telemetry.foxglove_live import FoxgloveLive

_BARS = "▁▂▃▄▅▆▇█"
_KEY_COMMANDS = {"a": "abort", "c": "confirm"}


def sparkline(values: Sequence[float], threshold: float, width: int = 60) -> Text:
    """|values| as bars scaled to 1.5 x threshold (or the peak); bars at or above threshold are red."""
    vals = [abs(v) for v in values[-width:] if math.isfinite(v)]
    text = Text()
    if not vals:
        return text.append("(no data)", style="dim")
    top = max(1.5 * threshold, *vals, 1e-9)
    for v in vals:
        bar = _BARS[min(len(_BARS) - 1, int(v / top * (len(_BARS) - 1) + 0.5))]
        text.append(bar, style="bold red" if v >= threshold else "green")
    return text


@dataclass(frozen=True)
class KeyState:
    pending: str | None = None  # command waiting for its `y`
    message: str = "keys: a abort, c confirm landing, q quit"
    quit: bool = False


def handle_key(state: KeyState, key: str) -> tuple[KeyState, str | None]:
    """(new state, command to send now or None)."""
    if key == "q":
        return replace(state, quit=True), None
    if state.pending is not None:
        if key == "y":
            return KeyState(message=f"sending {state.pending} ..."), state.pending
        return KeyState(message=f"{state.pending} cancelled"), None
    if key in _KEY_COMMANDS:
        cmd = _KEY_COMMANDS[key]
        return KeyState(pending=cmd, message=f"press y to {cmd.upper()}, any other key cancels"), None
    return state, None


def _fmt(v: Sequence[float] | None, digits: int = 3) -> str:
    if v is None:
        return "-"
    return "(" + ", ".join(f"{x:+.{digits}f}" for x in v) + ")"


def render(snap: StoreSnapshot, vehicle_id: str, keys: KeyState | None = None) -> RenderableType:
    """The whole screen from one snapshot of the latest-value store."""
    keys = keys or KeyState()
    L: dict[str, Any] = snap.latest
    alive = {True: Text("ALIVE", style="bold green"), False: Text("LOST", style="bold red")}.get(
        snap.alive if snap.alive is not None else False, Text("?")
    )
    if snap.alive is None:
        alive = Text("unknown", style="yellow")
    head = Table.grid(padding=(0, 2))
    st = L.get("state")
    if st is not None:
        head.add_row(
            Text(f"vehicle {vehicle_id}", style="bold"),
            alive,
            f"t {st.t_s:.2f} s",
            f"phase {st.phase}",
            f"mode {st.mode}",
            "armed" if st.armed else "disarmed",
            "landed" if st.landed else "airborne",
            f"battery {st.battery_v:.2f} V {st.battery_remaining * 100:.0f} %",
        )
        head.add_row("pos NED m", _fmt(st.pos_ned_m), "vel m/s", _fmt(st.vel_ned_m_s), "q", _fmt(st.q_wxyz))
    else:
        head.add_row(Text(f"vehicle {vehicle_id}", style="bold"), alive, "no state yet")
    obs = Table(title="tau_hat [N m] (bars: |tau|, red >= threshold)", expand=True)
    obs.add_column("axis", width=4)
    obs.add_column("now", width=9)
    obs.add_column("history")
    o = L.get("observer")
    threshold = o.threshold_nm if o is not None else math.nan
    for i, axis in enumerate("xyz"):
        now = f"{o.tau_body_nm[i]:+.3f}" if o is not None else "-"
        hist = [h[1 + i] for h in snap.tau_history]
        obs.add_row(axis, now, sparkline(hist, threshold if math.isfinite(threshold) else 1.0))
    if o is not None:
        obs.caption = f"threshold {threshold:.2f} N m, detector {'ARMED' if o.armed else 'off'}"
    arms = Table(title="arms", expand=True)
    for col in ("side", "q [rad]", "qdot [rad/s]", "current [A]", "temp [C]", "faults"):
        arms.add_column(col)
    a = L.get("arms")
    if a is not None:
        for side in ("right", "left"):
            j = getattr(a, side)
            arms.add_row(
                side,
                _fmt(j.q_rad, 2),
                _fmt(j.qdot_rad_s, 2),
                _fmt(j.current_a, 2),
                _fmt(j.temperature_c, 0),
                str(list(j.fault_flags)),
            )
    contacts = Table(title=f"contacts ({len(snap.contacts)})", expand=True)
    for col in ("t [s]", "arm", "point NED [m]", "tau [N m]", "angle"):
        contacts.add_column(col)
    for c in snap.contacts[-5:]:
        ang = "-" if c.angle_deg is None else f"{c.angle_deg:.0f} deg"
        contacts.add_row(f"{c.t_s:.2f}", str(c.arm), _fmt(c.point_world_m), _fmt(c.tau_body_nm, 2), ang)
    plan = Table.grid(padding=(0, 2))
    s = L.get("surface")
    if s is not None:
        inc_ci = "" if s.incline_ci95_deg is None else f" +- {s.incline_ci95_deg:.1f}"
        head_ci = "" if s.heading_ci95_deg is None else f" +- {s.heading_ci95_deg:.0f}"
        plan.add_row(
            "plane",
            f"incline {s.incline_deg:.1f}{inc_ci} deg",
            f"heading {s.heading_deg:.0f}{head_ci} deg",
            f"residual {s.residual_m * 1000:.1f} mm",
            f"{s.n_points} points",
        )
    lp = L.get("landing")
    if lp is not None:
        plan.add_row(
            "landing",
            f"approach {_fmt(lp.approach_ned_m, 2)}",
            f"touchdown {_fmt(lp.touchdown_ned_m, 2)}",
            f"yaw {lp.yaw_deg:.0f} deg",
            f"ee R {_fmt(lp.ee_right_body_m, 2)} L {_fmt(lp.ee_left_body_m, 2)}",
        )
    if s is None and lp is None:
        plan.add_row("plane", "no estimate yet")
    h = L.get("health")
    health = "health: -"
    if h is not None:
        links = " ".join(f"{k}:{'ok' if v else 'DOWN'}" for k, v in h.links_ok.items())
        rate = "-" if h.gyro_rate_hz is None else f"{h.gyro_rate_hz:.0f} Hz"
        health = f"health: {links}  gyro {rate}  drops {sum(h.drops.values())}  refused {h.commands_refused}"
    logs = Text("\n".join(f"[{m.level}] {m.text}" for m in snap.logs[-4:]) or "(no log)", style="dim")
    style = "bold yellow" if keys.pending else ""
    return Group(
        Panel(head),
        obs,
        arms,
        contacts,
        Panel(plan, title="surface / landing plan"),
        Text(health),
        logs,
        Text(keys.message, style=style),
    )


async def run_monitor(
    vehicle_id: str, cfg: GroundStationConfig, refresh_hz: float = 10.0, foxglove: FoxgloveLive | None = None
) -> int:
    """Interactive loop (needs a terminal on stdin for the keys); `foxglove` also gets every message."""
    import termios
    import tty

    from rich.live import Live

    on_message = None if foxglove is None else foxglove.write
    gs = await asyncio.to_thread(GroundStation(vehicle_id, cfg, on_message=on_message).open)
    loop = asyncio.get_running_loop()
    keyq: asyncio.Queue[str] = asyncio.Queue(maxsize=16)
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd) if sys.stdin.isatty() else None

    def on_key() -> None:
        ch = sys.stdin.read(1)
        if ch and not keyq.full():
            keyq.put_nowait(ch)

    state = KeyState()
    try:
        if old is not None:
            tty.setcbreak(fd)
            loop.add_reader(fd, on_key)
        with Live(render(gs.store.snapshot(), vehicle_id, state), refresh_per_second=refresh_hz) as live:
            while not state.quit:
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(1.0 / refresh_hz):
                        key = await keyq.get()
                        state, cmd = handle_key(state, key)
                        if cmd is not None:
                            reason = "operator at the monitor"
                            try:
                                rep = await asyncio.to_thread(gs.command, cmd, CommandRequest(reason=reason))
                                verdict = "OK" if rep.ok else ("REFUSED" if rep.refused else "FAILED")
                                state = KeyState(message=f"{cmd}: {verdict} {rep.message}")
                            except Exception as exc:  # show it, keep monitoring
                                state = KeyState(message=f"{cmd}: {exc}")
                live.update(render(gs.store.snapshot(), vehicle_id, state))
    finally:
        if old is not None:
            loop.remove_reader(fd)
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
        await asyncio.to_thread(gs.close)
    return 0
