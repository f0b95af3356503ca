"""Every Flight operation of MavsdkFlight, through real MAVSDK, against the MAVLink bridge (real time).

The bridge's autopilot is the simulator's PX4-like one; its status (mode, every COMMAND_LONG, setpoint
counts) is what PX4 would have seen, so the assertions are on the autopilot's side where they matter.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
from collections.abc import AsyncIterator, Callable
from typing import Any, TypeVar

import pytest

import uamflight.backends.mavsdk.release as mavsdk_release
from tests.backends.mavsdk.conftest import COMMAND_TIMEOUT_S
from uamflight.backends.mavsdk import MavsdkFlight
from uamflight.clock import RealClock
from uamflight.config import VehicleConfig
from uamflight.config.app import MavsdkFlightConfig
from uamflight.errors import FlightError
from uamflight_sim.wire.process import BridgeProcess

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

MAV_CMD_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_CMD_SET_MESSAGE_INTERVAL = 400, 176, 511
TAKEOFF_M = 1.0
T = TypeVar("T")


async def until(pred: Callable[[], bool], timeout_s: float, what: str) -> None:
    try:
        async with asyncio.timeout(timeout_s):
            while not pred():  # noqa: ASYNC110 (state that other processes change)
                await asyncio.sleep(0.02)
    except TimeoutError:
        raise AssertionError(f"not within {timeout_s} s: {what}") from None


async def bridge_until(
    bridge: BridgeProcess, pred: Callable[[dict[str, Any]], bool], timeout_s: float, what: str
) -> dict[str, Any]:
    async with asyncio.timeout(timeout_s):
        while True:
            st = await bridge.status()
            if pred(st):
                return st
            await asyncio.sleep(0.1)
    raise AssertionError(what)


@contextlib.asynccontextmanager
async def streaming(flight: MavsdkFlight, pos: tuple[float, float, float]) -> AsyncIterator[list[object]]:
    """What the mission's guidance does: a setpoint every 50 ms while this block runs."""
    target: list[object] = [pos]

    async def stream() -> None:
        while True:
            flight.set_position_ned(target[0], 0.0)  # type: ignore[arg-type]
            await asyncio.sleep(0.05)

    task = asyncio.create_task(stream())
    try:
        yield target
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


async def airborne(flight: MavsdkFlight) -> tuple[float, float, float]:
    home = flight.state().pos_ned_m
    await flight.arm()
    await flight.takeoff(TAKEOFF_M)
    await until(lambda: flight.state().pos_ned_m[2] < home[2] - TAKEOFF_M + 0.1, 15.0, "take-off altitude")
    return home


@pytest.mark.parametrize("flight", ["auto", "mavsdk", "serial"], indirect=True)
async def test_connect_health_and_sample_rates(flight: MavsdkFlight, bridge: BridgeProcess) -> None:
    st = flight.state()
    assert st.healthy and st.landed and not st.armed and st.mode == "disarmed"
    gyro: list[float] = []
    motors: list[tuple[float, tuple[float, ...]]] = []

    async def read_gyro() -> None:
        async for s in flight.gyro():
            gyro.append(s.t_s)

    async def read_motors() -> None:
        async for m in flight.motors():
            motors.append((m.t_s, m.u))

    tasks = [asyncio.create_task(read_gyro()), asyncio.create_task(read_motors())]
    await asyncio.sleep(4.0)
    for t in tasks:
        t.cancel()
    gyro_hz = (len(gyro) - 1) / (gyro[-1] - gyro[0])
    motor_hz = (len(motors) - 1) / (motors[-1][0] - motors[0][0])
    age_s = asyncio.get_running_loop().time() - gyro[-1]
    print(f"received: body rates {gyro_hz:.1f} Hz, motor commands {motor_hz:.1f} Hz, last {age_s:.4f} s old")
    assert gyro_hz == pytest.approx(flight.cfg.imu_rate_hz, rel=0.05)
    assert motor_hz == pytest.approx(flight.cfg.motor_rate_hz, rel=0.05)
    assert all(b > a for a, b in itertools.pairwise(gyro))  # every sample, in order
    assert all(u == (0.0, 0.0, 0.0, 0.0) for _, u in motors)  # disarmed: PWM_DISARMED reads as 0
    now = asyncio.get_running_loop().time()
    assert gyro[-1] <= now  # mapped onto the app clock, never in the future
    bst = await bridge.status()
    assert bst["intervals_us"]["105"] == pytest.approx(1e6 / flight.cfg.imu_rate_hz)  # HIGHRES_IMU
    assert bst["intervals_us"]["375"] == pytest.approx(
        1e6 / flight.cfg.motor_rate_hz
    )  # ACTUATOR_OUTPUT_STATUS
    # The unread streams are stopped (after ready); of PX4's onboard list the world streams ATTITUDE only,
    # the others it answers UNSUPPORTED, as PX4 does for a stream it lacks.
    await until(lambda: flight.stats.streams_stopped == ("ATTITUDE",), 5.0, "ATTITUDE stopped")
    bst = await bridge.status()
    assert bst["intervals_us"]["30"] == -1
    splitter = flight._splitter  # direct: the samples came through the app's own socket, not MAVSDK's
    if flight.cfg.direct_samples:
        assert (
            splitter is not None and splitter.stats.imu >= len(gyro) and splitter.stats.motors >= len(motors)
        )
        assert splitter.stats.forwarded_to_mavsdk > 0 and splitter.stats.forwarded_to_autopilot > 0
        if flight.cfg.url.startswith("serial://"):  # the frames came out of a byte stream, all good
            framer = splitter.framer  # type: ignore[attr-defined]
            assert framer.stats.frames > len(gyro) and framer.stats.crc_errors == 0
    else:
        assert splitter is None


async def test_arm_takeoff_offboard_position_velocity_land_disarm(
    flight: MavsdkFlight, bridge: BridgeProcess
) -> None:
    home = await airborne(flight)
    assert flight.state().armed and not flight.state().landed
    hover = (home[0], home[1], home[2] - TAKEOFF_M)
    async with streaming(flight, hover) as target:
        await asyncio.sleep(0.3)
        await flight.start_offboard()
        assert flight.state().mode == "offboard"
        await bridge_until(bridge, lambda s: s["mode"] == "offboard", 2.0, "autopilot in offboard")
        target[0] = (home[0] + 0.5, home[1], hover[2])
        await until(
            lambda: abs(flight.state().pos_ned_m[0] - home[0] - 0.5) < 0.05, 10.0, "position setpoint"
        )
        assert flight.state().mode == "offboard"
        motors = [m async for m in _take(flight.motors(), 20)]
        assert all(0.3 < u < 0.7 for m in motors for u in m.u)  # hovering: u ~ MPC_THR_HOVER 0.5
    # velocity setpoints: climb 0.3 m/s for 1 s
    z0 = flight.state().pos_ned_m[2]
    for _ in range(20):
        flight.set_velocity_ned((0.0, 0.0, -0.3), 0.0)
        await asyncio.sleep(0.05)
    assert flight.state().pos_ned_m[2] < z0 - 0.15
    async with streaming(flight, flight.state().pos_ned_m):
        await flight.hold()
        assert flight.state().mode == "hold"
        with pytest.raises(FlightError, match="disarm refused"):
            await flight.disarm()  # PX4 refuses to disarm in the air
        await flight.land()
        assert flight.state().mode == "land"
    await until(lambda: flight.state().landed, 20.0, "landed")
    if flight.state().armed:
        with contextlib.suppress(FlightError):  # PX4 may auto-disarm first (COM_DISARM_LAND)
            await flight.disarm()
    await until(lambda: not flight.state().armed, 5.0, "disarmed")
    st = await bridge.status()
    assert not st["armed"] and st["landed"]
    arm_cmds = [c for c in st["commands"] if c[1] == MAV_CMD_ARM_DISARM]
    assert arm_cmds and all(c[2][1] != 21196 for c in arm_cmds)  # never forced (arm_force = kill)


async def _take(it: AsyncIterator[T], n: int) -> AsyncIterator[T]:
    k = 0
    async for x in it:
        yield x
        k += 1
        if k >= n:
            return


async def test_offboard_refused_without_setpoints(flight: MavsdkFlight, bridge: BridgeProcess) -> None:
    await airborne(flight)
    with pytest.raises(FlightError, match="offboard"):
        await flight.start_offboard()
    st = await bridge.status()
    assert st["mode"] != "offboard" and st["setpoints"] == 0
    assert any(c[1] == MAV_CMD_DO_SET_MODE and c[2][1] == 6 for c in st["commands"])  # PX4 said no, not us
    # TEMPORARILY_REJECTED is MAVLink's "try again later": sent again command_retries times, then final.
    retries = flight.cfg.command_retries
    assert flight.stats.command_retries == retries
    assert sum(c[1] == MAV_CMD_DO_SET_MODE and c[2][1] == 6 for c in st["commands"]) == 1 + retries
    assert flight.state().mode in ("takeoff", "hold")
    await flight.land()


async def test_stalled_setpoints_stop_on_the_wire_and_px4_fails_safe(
    flight: MavsdkFlight, bridge: BridgeProcess
) -> None:
    home = await airborne(flight)
    async with streaming(flight, (home[0], home[1], home[2] - TAKEOFF_M)):
        await asyncio.sleep(0.3)
        await flight.start_offboard()
        await asyncio.sleep(1.0)
    # the mission stalled: no set_* call any more. MAVSDK must not keep offboard alive for it.
    stalled = await bridge.status()
    st = await bridge_until(
        bridge,
        lambda s: s["mode"] == "failsafe" or s["failsafe_latched"],
        2.0,
        "autopilot offboard-loss failsafe",
    )
    assert st["setpoints"] <= stalled["setpoints"] + 1  # nothing re-sent behind the mission's back
    await until(lambda: flight.state().mode == "failsafe", 2.0, "backend reports the failsafe")
    await asyncio.sleep(1.0)
    assert (await bridge.status())["setpoints"] == st["setpoints"]
    # PX4's failsafe: hold, then land, then disarm, all without us
    await until(lambda: flight.state().landed and not flight.state().armed, 25.0, "failsafe landing")


async def test_stale_setpoint_is_not_forwarded(flight: MavsdkFlight, bridge: BridgeProcess) -> None:
    before = (await bridge.status())["setpoints"]
    flight.set_position_ned((0.0, 0.0, -1.0), 0.0)
    await until(lambda: flight.stats.setpoints_sent == 1, 2.0, "one setpoint sent")
    await bridge_until(bridge, lambda s: s["setpoints"] == before + 1, 2.0, "one setpoint arrived")
    with pytest.raises(FlightError):
        flight.set_position_ned((math.nan, 0.0, -1.0), 0.0)
    # An event loop that froze for 0.6 s after the call: that setpoint is stale by the time it could go
    flight.set_position_ned((0.0, 0.0, -1.0), 0.0)
    import time

    time.sleep(0.6)  # noqa: ASYNC251 (on purpose: the stall)
    await asyncio.sleep(0.3)
    assert flight.stats.setpoints_stale == 1 and flight.stats.setpoints_sent == 1


async def test_link_loss_reports_unhealthy_and_commands_fail_typed(
    flight: MavsdkFlight, bridge: BridgeProcess
) -> None:
    assert flight.state().healthy
    await bridge.set_link(False)
    await until(lambda: not flight.state().healthy, 2.0, "link loss seen")
    assert flight.state().mode == "unknown" and flight.stats.link_losses == 1
    with pytest.raises(FlightError):
        await flight.arm()
    await bridge.set_link(True)
    await until(lambda: flight.state().healthy, 3.0, "link back")
    # Any stream restores `healthy`; the mode comes with the next 1 Hz HEARTBEAT.
    await until(lambda: flight.state().mode == "disarmed", 3.0, "mode back from the heartbeat")


async def test_a_command_lost_on_the_link_is_sent_again(flight: MavsdkFlight, bridge: BridgeProcess) -> None:
    """Issue #21 (30 % MAVLink loss lost the offboard switch): the link is down when the command goes
    out, nothing answers within command_timeout_s, and the command is sent again once the link is back."""
    home = await airborne(flight)
    async with streaming(flight, (home[0], home[1], home[2] - TAKEOFF_M)):
        await asyncio.sleep(0.3)
        await bridge.set_link(False)
        switch = asyncio.create_task(flight.start_offboard())
        await asyncio.sleep(COMMAND_TIMEOUT_S + 0.5)  # the first attempt is lost whole
        await bridge.set_link(True)
        async with asyncio.timeout(3 * COMMAND_TIMEOUT_S):
            await switch
        st = await bridge_until(bridge, lambda s: s["mode"] == "offboard", 2.0, "autopilot in offboard")
    assert st["mode"] == "offboard" and flight.stats.command_retries >= 1
    await flight.land()


async def test_close_while_a_call_is_inside_mavsdk_frees_the_instance_after_it(
    bridge: BridgeProcess, vehicle: VehicleConfig
) -> None:
    """CI once segfaulted: close() destroyed MAVSDK while an executor worker was inside `land()` with the
    link down (the coroutine had given up; the C++ call had not). The instance must outlive the call."""
    cfg = MavsdkFlightConfig(url=f"udpin://127.0.0.1:{bridge.port}", command_timeout_s=0.5, command_retries=0)
    flight = MavsdkFlight(cfg, vehicle, RealClock())
    await flight.open()
    try:
        async with asyncio.TaskGroup() as tg:
            run = tg.create_task(flight.run(), name="mavsdk.run")
            await flight.connect()
            await until(lambda: flight.state().healthy, 10.0, "healthy")
            await bridge.set_link(False)
            await until(lambda: not flight.state().healthy, 2.0, "link loss seen")
            with pytest.raises(FlightError, match="no answer"):
                await flight.land()  # the coroutine gives up after 0.5 s; MAVSDK's own call goes on
            run.cancel()
        executor, core = flight._executor, flight._mavsdk
        assert executor is not None and core is not None
        assert executor.in_flight > 0, "land() returned within 0.5 s: nothing to test"
        flight.close()
        assert mavsdk_release.pending() == 1
        assert core._mavsdk._handle is not None, "destroyed under a running call"
        # Polled, not executor.wait_settled in to_thread: that wait would be a call in flight itself.
        await until(lambda: executor.in_flight == 0, 30.0, "land() returned")
        await until(lambda: mavsdk_release.pending() == 0, 2.0, "released once the call ended")
        assert core._mavsdk._handle is None
    finally:
        flight.close()


@pytest.mark.parametrize("flight", ["auto", "mavsdk", "serial"], indirect=True)
async def test_an_autopilot_reboot_starts_the_sample_clock_over_and_asks_the_rates_again(
    flight: MavsdkFlight, bridge: BridgeProcess
) -> None:
    """Issue #21: a new boot counts its clock from zero and has forgotten our message intervals."""
    gyro: list[float] = []

    async def read_gyro() -> None:
        async for s in flight.gyro():
            gyro.append(s.t_s)

    reader = asyncio.create_task(read_gyro())
    try:
        await asyncio.sleep(1.0)
        await bridge.request("reboot", down_s=1.5)
        await until(lambda: not flight.state().healthy, 2.0, "the link lost while it boots")
        t_down = asyncio.get_running_loop().time()
        await until(lambda: flight.stats.autopilot_reboots == 1, 5.0, "the new boot seen")
        await until(lambda: flight.state().healthy and flight.state().mode == "disarmed", 3.0, "back")
        await asyncio.sleep(2.0)
    finally:
        reader.cancel()
    after = [t for t in gyro if t > t_down + 2.0]
    gyro_hz = (len(after) - 1) / (after[-1] - after[0])
    assert gyro_hz == pytest.approx(flight.cfg.imu_rate_hz, rel=0.05)  # asked again: not PX4's 50 Hz
    # On the app clock, in order, none in the future, and spaced as taken (not piled 1 us apart behind
    # the last sample of the old boot).
    now = asyncio.get_running_loop().time()
    assert all(b > a for a, b in itertools.pairwise(gyro)) and gyro[-1] <= now
    steps = [b - a for a, b in itertools.pairwise(after)]
    assert min(steps) > 1e-3, min(steps)
    assert after[-1] == pytest.approx(now, abs=0.1)
