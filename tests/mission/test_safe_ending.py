"""The safe ending (`Mission._safe_ending` via `Mission.run`) on the fakes, for every class of reason.

Derived from runner.py: in the air in offboard, the mission's own decisions and its timeouts fly home
(the only ground known to be flat) whatever the failsafe; every other reason (a link or servo fault, a
refused command) follows the configured failsafe: `land_in_place` holds `hold_s`, then lands where it
is; `return_and_land` flies home. Not in offboard, it lands in place. On the ground it only disarms. The
expected sets below are written out (not read from runner.GO_HOME) so that a change of the rule fails.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator
from typing import Literal

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import (
    FlightError,
    JointLimitError,
    LinkError,
    MissionAborted,
    ServoBusError,
    ServoLost,
    ServoTimeout,
    UnreachableError,
)
from uamflight.mission.result import MissionResult
from uamflight.mission.runner import Mission
from uamflight.reasons import Reason

HOME = (0.0, 0.0, 0.0)
OVER_ROOF = (2.0, 0.5, -1.5)

# The reasons that fly home whatever the configured failsafe.
FLY_HOME = {
    "no_roof", "incline_too_steep", "residual_too_high", "plane_uncertain", "too_few_contacts", "unreachable",
    "degenerate_contacts", "operator_abort", "probe_start_unreachable", "shutdown_signal", "low_battery",
    "preflight_timeout", "takeoff_timeout", "approach_timeout", "probe_timeout", "plan_timeout",
    "confirm_timeout", "align_timeout", "set_arms_timeout", "land_timeout", "servo_timeout",
}  # fmt: skip
# The reasons a mission ends on that follow the configured failsafe instead.
FAILSAFE = {
    "servo_lost", "arm_unreachable", "raise_arm_failed", "not_on_ground", "bad_setpoint", "no_setpoint",
    "link_error", "flight_error", "arms_error", "joint_limit_error", "servo_error", "servo_bus_error",
    "servo_checksum_error", "servo_protocol_error", "servo_fault", "model_error", "unreachable_error",
    "degenerate_geometry_error", "landing_refused",
}  # fmt: skip
# Never the reason of a safe ending: landed, or the run itself did not end (SITL, campaign workers).
NOT_AN_ENDING = {"", "sim_time_exceeded", "wall_time_exceeded", "exception", "worker_died", "worker_timeout"}

Ending = Literal["home", "in_place", "disarm_only"]


def test_every_reason_is_in_exactly_one_class() -> None:
    classes = (FLY_HOME, FAILSAFE, NOT_AN_ENDING)
    assert set().union(*classes) == {r.value for r in Reason}
    assert sum(map(len, classes)) == len(Reason)


def _world(vehicle: VehicleConfig) -> FakeWorld:
    return FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})


def _cfg(mission: MissionConfig, action: str) -> MissionConfig:
    return mission.model_copy(update={"failsafe": mission.failsafe.model_copy(update={"action": action})})


def _fly(
    vehicle: VehicleConfig,
    cfg: MissionConfig,
    end: BaseException,
    in_air: bool = True,
    mode: str = "offboard",
) -> tuple[MissionResult, FakeWorld, Ending]:
    """Run a mission whose sequence is: in the air over the roof (or on the ground), 0.5 s, then `end`."""
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, cfg)

    async def sequence() -> None:
        m.io.home_ned_m = HOME
        await w.arms.enable()
        if in_air:
            w.flight.put_in_air(OVER_ROOF, mode)  # type: ignore[arg-type]
            if mode == "offboard":
                m.io.guidance.hold_here()
                m.io.checks.offboard_started()
        else:
            await w.flight.arm()
        await m.io.wait(0.5)
        raise end

    m._sequence = sequence  # type: ignore[method-assign]
    res = w.run_until_complete(m.run, max_s=300.0)
    st = w.flight.state()
    assert not st.armed and st.landed, "every ending is on the ground and disarmed"
    assert res.disarmed
    if "failsafe" not in [p.name for p in res.phases]:
        return res, w, "disarm_only"
    x, y, _ = st.pos_ned_m
    if math.dist((x, y), HOME[:2]) < 0.1:
        return res, w, "home"
    assert math.dist((x, y), OVER_ROOF[:2]) < 0.1, st.pos_ned_m
    return res, w, "in_place"


def _hold_before_landing_s(res: MissionResult, w: FakeWorld) -> float:
    start = next(p.start_s for p in res.phases if p.name == "failsafe")
    return w.flight.called("land")[0] - start


@pytest.mark.parametrize("reason", sorted(FLY_HOME | FAILSAFE))
@pytest.mark.parametrize("action", ["land_in_place", "return_and_land"])
def test_own_decisions_fly_home_faults_follow_the_failsafe(
    vehicle: VehicleConfig, mission: MissionConfig, reason: str, action: str
) -> None:
    res, w, ending = _fly(vehicle, _cfg(mission, action), MissionAborted(Reason(reason), "test"))
    assert (res.outcome, res.reason) == ("aborted", reason)
    expected = "home" if reason in FLY_HOME or action == "return_and_land" else "in_place"
    assert ending == expected
    if ending == "in_place":  # the configured hold first, at the spot
        assert _hold_before_landing_s(res, w) >= mission.failsafe.hold_s - 1e-6
    else:
        assert res.touched_down  # flew back and touched down at home by the mission's own rule


@pytest.mark.parametrize(
    ("error", "reason", "ending"),
    [
        (LinkError("the autopilot left offboard (now 'hold')"), "link_error", "in_place"),
        (FlightError("land refused"), "flight_error", "in_place"),
        (JointLimitError("outside its limits"), "joint_limit_error", "in_place"),
        (ServoLost((13,), "hold"), "servo_lost", "in_place"),
        (ServoTimeout((13,), 0.002), "servo_timeout", "home"),
        (UnreachableError("out of reach"), "unreachable_error", "in_place"),
        (TimeoutError(), "probe_timeout", "home"),  # a phase's own timeout, as Mission._phase names it
    ],
)
def test_an_error_ends_on_its_class_reason(
    vehicle: VehicleConfig, mission: MissionConfig, error: BaseException, reason: str, ending: str
) -> None:
    if isinstance(error, TimeoutError):
        # A TimeoutError becomes the running phase's `<name>_timeout` (here "probe").
        w = _world(vehicle)
        m = Mission(w.flight, w.arms, w.clock, vehicle, _cfg(mission, "land_in_place"))

        async def sequence() -> None:
            m.io.home_ned_m = HOME
            await w.arms.enable()
            w.flight.put_in_air(OVER_ROOF)
            m.io.guidance.hold_here()

            async def probe() -> None:
                await m.io.wait(0.5)
                raise error

            await m._phase("probe", probe())

        m._sequence = sequence  # type: ignore[method-assign]
        res = w.run_until_complete(m.run, max_s=300.0)
        assert (res.reason, res.phases[0].name, res.phases[1].name) == (reason, "probe", "failsafe")
        assert math.dist(w.flight.state().pos_ned_m[:2], HOME[:2]) < 0.1
        return
    res, _, got = _fly(vehicle, _cfg(mission, "land_in_place"), error)
    assert (res.outcome, res.reason, got) == ("aborted", reason, ending)


def test_an_operator_abort_reports_the_first_request(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)

    async def sequence() -> None:
        m.io.home_ned_m = HOME
        await w.arms.enable()
        w.flight.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()
        await m.io.wait(0.5)
        m.abort(Reason.SHUTDOWN_SIGNAL, "SIGTERM in flight")
        m.abort()  # a second request does not replace the first one's reason
        await m.io.wait(10.0)

    m._sequence = sequence  # type: ignore[method-assign]
    res = w.run_until_complete(m.run, max_s=300.0)
    assert (res.reason, res.message) == ("shutdown_signal", "SIGTERM in flight")
    assert math.dist(w.flight.state().pos_ned_m[:2], HOME[:2]) < 0.1


@pytest.mark.parametrize("reason", ["no_roof", "servo_lost"])
def test_on_the_ground_it_only_disarms(vehicle: VehicleConfig, mission: MissionConfig, reason: str) -> None:
    _res, w, ending = _fly(vehicle, mission, MissionAborted(Reason(reason), "test"), in_air=False)
    assert ending == "disarm_only" and w.flight.called("land") == [] and w.flight.called("disarm")


def test_going_home_needs_offboard(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    """An own reason outside offboard (e.g. a take-off that timed out) lands in place, without the hold."""
    res, w, ending = _fly(vehicle, mission, MissionAborted(Reason.TAKEOFF_TIMEOUT, "test"), mode="hold")
    assert ending == "in_place"
    assert _hold_before_landing_s(res, w) < mission.failsafe.hold_s


def test_a_failed_way_home_lands_in_place(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, mission)
    w.arms.stuck.add("right")  # the arms cannot stow: return_and_land times out on set_arms_s

    async def sequence() -> None:
        m.io.home_ned_m = HOME
        await w.arms.enable()
        w.arms.q_rad["right"] = tuple(q + 0.3 for q in w.arms.q_rad["right"])  # type: ignore[assignment]
        w.flight.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()
        await m.io.wait(0.5)
        raise MissionAborted(Reason.NO_ROOF, "test")

    m._sequence = sequence  # type: ignore[method-assign]
    res = w.run_until_complete(m.run, max_s=600.0)
    assert "return home failed" in res.message and "landing in place" in res.message
    st = w.flight.state()
    assert not st.armed and st.landed and res.outcome == "aborted"
    assert math.dist(st.pos_ned_m[:2], OVER_ROOF[:2]) < 0.1


@pytest.mark.parametrize("stream", ["arms", "gyro"])
def test_a_dead_sample_stream_ends_through_the_safe_ending(
    vehicle: VehicleConfig, mission: MissionConfig, stream: str
) -> None:
    """Issue #21, found on the wire path: an arms stream that died with a bus error (an unplugged
    adapter) ended the mission's TaskGroup at once, no safe ending, the vehicle left in the air. A dead
    stream is now the mission's abort with the error's reason, and the failsafe brings it down."""
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, _cfg(mission, "land_in_place"))
    w.arms.samples_hz, w.flight.gyro_hz = 50.0, 50.0
    port = w.arms if stream == "arms" else w.flight
    live = port.samples if stream == "arms" else w.flight.gyro  # type: ignore[attr-defined]

    async def dies() -> AsyncIterator[object]:
        async for s in live():
            if w.clock.now() > 1.0:
                raise ServoBusError("servo port /dev/ttyUSB0 failed: EIO")
            yield s

    setattr(port, "samples" if stream == "arms" else "gyro", dies)

    async def sequence() -> None:
        m.io.home_ned_m = HOME
        await w.arms.enable()
        w.flight.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()
        await m.io.wait(30.0)

    m._sequence = sequence  # type: ignore[method-assign]
    res = w.run_until_complete(m.run, max_s=300.0)
    st = w.flight.state()
    assert (res.outcome, res.reason) == ("aborted", "servo_bus_error"), res.message
    assert not st.armed and st.landed and res.disarmed
    assert math.dist(st.pos_ned_m[:2], OVER_ROOF[:2]) < 0.1  # the failsafe's landing in place


def _fly_through_a_reboot(
    vehicle: VehicleConfig, mission: MissionConfig, boot_after_s: float | None
) -> tuple[MissionResult, FakeWorld]:
    """In the air in offboard; at 0.5 s the autopilot reboots: the link goes (the mission's view of the
    vehicle is stale: armed, in the air), the motors stop and the vehicle drops to the ground; it comes
    back `boot_after_s` later as a new boot, disarmed and landed (None: it never comes back). A landing
    command to it waits for its answer while it boots, and is refused by the disarmed new boot."""
    w = _world(vehicle)
    m = Mission(w.flight, w.arms, w.clock, vehicle, _cfg(mission, "land_in_place"))
    f = w.flight
    t_down: list[float] = []
    step = f.step

    def step_through_reboot(t_s: float, dt_s: float) -> None:
        if t_down and not f.healthy and boot_after_s is not None and t_s >= t_down[0] + boot_after_s:
            f.healthy, f.armed, f.mode, f.landed = True, False, "disarmed", True
            f.pos_ned_m = (f.pos_ned_m[0], f.pos_ned_m[1], f.ground_z_ned_m)
        step(t_s, dt_s)

    async def land() -> None:
        f._call(w.clock.now(), "land")
        async with w.clock.timeout(10.0):
            while not f.healthy:
                await w.clock.sleep(0.05)
        raise FlightError("land refused: DENIED")  # the new boot is disarmed

    f.step = step_through_reboot  # type: ignore[method-assign]
    f.land = land  # type: ignore[method-assign]

    async def sequence() -> None:
        m.io.home_ned_m = HOME
        await w.arms.enable()
        f.put_in_air(OVER_ROOF)
        m.io.guidance.hold_here()
        m.io.checks.offboard_started()
        await m.io.wait(0.5)
        f.healthy = False
        t_down.append(w.clock.now())
        raise LinkError("autopilot link lost: nothing for 0.50 s")

    m._sequence = sequence  # type: ignore[method-assign]
    return w.run_until_complete(m.run, max_s=300.0), w


@pytest.mark.parametrize("boot_after_s", [1.0, 5.0])
def test_an_autopilot_back_from_a_reboot_disarmed_is_an_ending_on_the_ground(
    vehicle: VehicleConfig, mission: MissionConfig, boot_after_s: float
) -> None:
    """Issue #21 (the wire campaign's autopilot-reboot case): back during the failsafe's hold (1 s), or
    while the landing command waits for its answer (5 s). A disarmed vehicle is down: nothing to land,
    the mission's ending is `aborted link_error` on the ground, not `failed`."""
    res, w = _fly_through_a_reboot(vehicle, mission, boot_after_s)
    assert (res.outcome, res.reason) == ("aborted", "link_error"), res.message
    assert res.disarmed and not w.flight.state().armed
    assert "nothing to land" in res.message
    assert ("came back disarmed" in res.message) == (boot_after_s > mission.failsafe.hold_s)
    assert not w.flight.called("arm")  # never armed again


def test_an_autopilot_that_never_comes_back_is_a_failed_ending(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    res, _ = _fly_through_a_reboot(vehicle, mission, None)
    assert res.outcome == "failed" and "the safe ending failed too" in res.message, res.message
