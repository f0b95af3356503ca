"""A few mission phases (`mission/phases.py`) against the fakes, on the mission clock."""

from __future__ import annotations

import asyncio
import itertools
import math
from collections.abc import Awaitable, Callable

import pytest

from tests.fakes import FakeWorld
from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import FlightError, MissionAborted
from uamflight.mission import phases
from uamflight.mission.guidance import GuidanceLimits
from uamflight.mission.runner import Mission
from uamflight.model.frames import euler_to_quat, quat_mul


def _setup(vehicle: VehicleConfig, mission: MissionConfig) -> tuple[FakeWorld, Mission]:
    w = FakeWorld({s: vehicle.arms[s].stowed_q_rad for s in ("right", "left")})
    return w, Mission(w.flight, w.arms, w.clock, vehicle, mission)


def _in_air(vehicle: VehicleConfig, mission: MissionConfig) -> tuple[FakeWorld, Mission]:
    """Hovering at take-off height with a setpoint to hold (the fakes after take-off)."""
    w, m = _setup(vehicle, mission)
    w.flight.put_in_air((0.0, 0.0, -1.1))
    m.io.guidance.hold_here()
    return w, m


def _run(w: FakeWorld, m: Mission, phase: Callable[[], Awaitable[None]], max_s: float = 300.0) -> None:
    """The phase with the setpoint streamer running, as Mission.run runs them."""

    async def main() -> None:
        async with asyncio.TaskGroup() as tg:
            stream = tg.create_task(m.io.guidance.run(), name="guidance.stream")
            try:
                await phase()
            finally:
                stream.cancel()

    w.run_until_complete(main, max_s)


def _raised(w: FakeWorld, m: Mission, phase: Callable[[], Awaitable[None]]) -> Exception:
    """The exception the phase ended with (it must end with one)."""
    box: list[Exception] = []

    async def guarded() -> None:
        try:
            await phase()
        except Exception as exc:
            box.append(exc)

    _run(w, m, guarded)
    assert box, "the phase ended without an error"
    return box[0]


def test_preflight_passes_on_the_ground_and_stows_the_arms(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w, m = _setup(vehicle, mission)
    _run(w, m, lambda: phases.preflight(m.io, m.arms, m.pipeline, mission))
    assert w.flight.called("connect") and w.arms.enabled
    assert m.io.home_ned_m == w.flight.pos_ned_m


def test_preflight_refuses_in_the_air(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    w.flight.put_in_air((0.0, 0.0, -1.0), mode="hold")
    exc = _raised(w, m, lambda: phases.preflight(m.io, m.arms, m.pipeline, mission))
    assert isinstance(exc, MissionAborted) and exc.reason == "not_on_ground"
    assert not w.arms.enabled  # refused before the arms got torque


def test_preflight_waits_for_health_until_its_timeout(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    w.flight.healthy = False
    exc = _raised(w, m, lambda: phases.preflight(m.io, m.arms, m.pipeline, mission))
    assert isinstance(exc, TimeoutError)
    assert w.clock.now() == pytest.approx(mission.timeouts.preflight_s, abs=0.021)
    assert w.flight.called("arm") == [] and not w.arms.enabled


def test_a_failing_connect_is_a_flight_error(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    w.flight.fail["connect"] = FlightError("no heartbeat")
    exc = _raised(w, m, lambda: phases.preflight(m.io, m.arms, m.pipeline, mission))
    assert isinstance(exc, FlightError)


def test_takeoff_climbs_then_starts_offboard(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    _run(w, m, lambda: phases.takeoff(m.io, mission))
    st = w.flight.state()
    assert st.mode == "offboard" and m.io.checks.offboard
    assert st.pos_ned_m[2] == pytest.approx(-mission.takeoff_altitude_m, abs=0.1)
    assert m.io.guidance.streaming


def test_the_setpoint_stream_goes_on_while_the_offboard_switch_waits_for_its_ack(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """Issue #21 (30 % MAVLink loss): the switch waited seconds for an ACK (resent, command_retries) while
    the mission's heartbeat stopped, so did the setpoints, and PX4 turned the switch down for want of a
    fresh one. Here the fake's switch takes 3 s of mission time, as on a lossy link: the stream goes on."""
    w, m = _setup(vehicle, mission)
    fake_switch = w.flight.start_offboard

    async def slow_switch() -> None:
        await w.clock.sleep(3.0)
        await fake_switch()  # refuses without a setpoint younger than 0.5 s, as PX4

    w.flight.start_offboard = slow_switch  # type: ignore[method-assign]
    _run(w, m, lambda: phases.takeoff(m.io, mission))
    assert w.flight.state().mode == "offboard"
    (t_switch,) = w.flight.called("start_offboard")
    during = [t for t in w.flight.called("set_position_ned") if t_switch - 3.0 <= t <= t_switch]
    gaps = [b - a for a, b in itertools.pairwise(during)]
    assert len(during) >= 3.0 * GuidanceLimits().rate_hz * 0.9 and max(gaps) < 0.2


def test_takeoff_times_out_on_the_mission_clock(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    w.flight.takeoff_ceiling_m = 0.5  # the climb stalls below the take-off altitude
    exc = _raised(w, m, lambda: phases.takeoff(m.io, mission))
    assert isinstance(exc, TimeoutError)
    assert w.clock.now() == pytest.approx(mission.timeouts.takeoff_s, abs=0.021)
    assert w.flight.called("start_offboard") == []


def _hover_over(w: FakeWorld, m: Mission, roof_z_ned_m: float) -> None:
    w.flight.ground_z_ned_m = roof_z_ned_m
    w.flight.put_in_air((1.0, 0.0, roof_z_ned_m - 1.0))
    m.io.guidance.hold_here()
    m.io.checks.offboard_started()


def test_touchdown_on_a_roof_lands_and_disarms(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    w, m = _setup(vehicle, mission)
    roof_z = -0.6
    _hover_over(w, m, roof_z)
    _run(w, m, lambda: phases.descend_and_touch_down(m.io, m.record, mission, (1.0, 0.0, roof_z), None, 30.0))
    assert m.result.touched_down and m.result.disarmed
    st = w.flight.state()
    assert st.landed and not st.armed and st.pos_ned_m[2] == pytest.approx(roof_z)
    # Supported for TOUCHDOWN_HOLD_S on the roof before the autopilot landing is commanded.
    reached_s = 1.0 / mission.landing.descend_speed_m_s  # 1 m down at the landing speed
    assert w.flight.called("land")[0] >= reached_s + phases.TOUCHDOWN_HOLD_S - 0.05


def test_a_planned_landing_comes_down_fast_to_the_slow_zone(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """The planned touchdown is known: fast down to slow_above_touchdown_m over it, then at the landing
    speed; the same descent on unknown ground (planned=False) is slow the whole way (test above)."""
    w, m = _setup(vehicle, mission)
    roof_z = -0.6
    _hover_over(w, m, roof_z)
    ld = mission.landing
    vz: list[tuple[float, float]] = []  # (height over the touchdown [m], setpoint speed down [m/s])
    last: list[float] = []
    set_position = w.flight.set_position_ned

    def watch(pos_ned_m: tuple[float, float, float], yaw_rad: float) -> None:
        t = w.clock.now()
        if last and t > last[0]:
            vz.append((roof_z - pos_ned_m[2], (pos_ned_m[2] - last[1]) / (t - last[0])))
        last[:] = [t, pos_ned_m[2]]
        set_position(pos_ned_m, yaw_rad)

    w.flight.set_position_ned = watch  # type: ignore[method-assign]
    target = (1.0, 0.0, roof_z)
    _run(w, m, lambda: phases.descend_and_touch_down(m.io, m.record, mission, target, None, 30.0, True))
    assert m.result.touched_down and m.result.disarmed
    assert ld.fast_descend_speed_m_s > ld.descend_speed_m_s
    high = [v for h, v in vz if h > ld.slow_above_touchdown_m + 0.05 and v > 0.0]
    low = [v for h, v in vz if 0.0 < h < ld.slow_above_touchdown_m - 0.05]
    assert high and max(high) == pytest.approx(ld.fast_descend_speed_m_s, rel=0.05)
    assert low and max(low) == pytest.approx(ld.descend_speed_m_s, rel=0.05)
    fast_s = (1.0 - ld.slow_above_touchdown_m) / ld.fast_descend_speed_m_s
    slow_s = ld.slow_above_touchdown_m / ld.descend_speed_m_s
    assert w.flight.called("land")[0] == pytest.approx(fast_s + slow_s + phases.TOUCHDOWN_HOLD_S, abs=0.3)


def test_no_touchdown_while_the_vehicle_follows_its_setpoint(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """No roof where it was expected: the vehicle follows the setpoint below the target, never supported."""
    w, m = _setup(vehicle, mission)
    _hover_over(w, m, 0.0)
    target = (1.0, 0.0, -0.6)  # the roof was estimated 0.6 m above the ground
    exc = _raised(w, m, lambda: phases.descend_and_touch_down(m.io, m.record, mission, target, None, 10.0))
    assert isinstance(exc, TimeoutError)
    assert w.flight.called("land") == [] and not m.result.touched_down
    assert w.flight.state().pos_ned_m[2] == pytest.approx(target[2] + 0.3, abs=1e-6)


@pytest.mark.parametrize("arms_out", ["at_start", "before_crossing"])
def test_approach_unfolds_the_arms_where_configured(
    vehicle: VehicleConfig, mission: MissionConfig, arms_out: str
) -> None:
    approach = mission.approach.model_copy(
        update={"arms_out": arms_out, "probe_start_ned_m": (2.0, 0.0, -1.2)}
    )
    bias = mission.observer.bias_calibration.model_copy(update={"enabled": False})
    observer = mission.observer.model_copy(update={"bias_calibration": bias})
    cfg = mission.model_copy(update={"approach": approach, "observer": observer})
    w, m = _in_air(vehicle, cfg)
    # (vehicle north, down [m], the goal) of every arm command
    commands: list[tuple[float, float, tuple[float, float, float]]] = []
    command = w.arms.command

    def watch(side: str, q_rad: tuple[float, float, float], speed_rad_s: float) -> None:
        commands.append((w.flight.pos_ned_m[0], w.flight.pos_ned_m[2], q_rad))
        command(side, q_rad, speed_rad_s)  # type: ignore[arg-type]

    w.arms.command = watch  # type: ignore[assignment, method-assign]

    async def enabled_then_approach() -> None:
        await w.arms.enable()  # preflight's part
        await phases.approach(m.io, m.arms, m.pipeline, m.record, cfg)

    _run(w, m, enabled_then_approach)
    # The probing pose first, above the take-off point at the crossing height (the higher of here and
    # the start): on the way across, or (before_crossing) before it.
    north_m, down_m, q = commands[0]
    assert north_m == pytest.approx(0.0, abs=0.06) and down_m == pytest.approx(-1.2, abs=0.06)
    assert q == pytest.approx(cfg.probing.pose_q_rad["right"])
    stroke_start = [c for c in commands if c[2] != pytest.approx(cfg.probing.pose_q_rad["right"])]
    stroke_start = [c for c in stroke_start if c[2] != pytest.approx(cfg.probing.pose_q_rad["left"])]
    if arms_out == "at_start":  # the stroke start (lower than the pose) only at the probing start
        assert min(c[0] for c in stroke_start) == pytest.approx(2.0, abs=0.06)
    else:
        assert max(c[0] for c in stroke_start) == pytest.approx(0.0, abs=0.06)
    for s in ("right", "left"):
        assert m.arms.ee_body(s) == pytest.approx(cfg.probing.start_body_m[s], abs=0.01)  # type: ignore[arg-type]


def test_move_joints_trims_a_loaded_servo_onto_its_goal_and_keeps_the_goal(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w, m = _in_air(vehicle, mission)
    w.arms.sag_rad["left"] = (0.0, 0.02, 0.0)  # q2 rises from stowed and stops 1.1 deg short (tol 0.01)
    goal = {"left": (-1.0472, -0.3, -1.6)}

    async def move() -> None:
        await w.arms.enable()
        await m.arms.move_joints(goal, timeout_s=5.0, tol_rad=0.01)  # type: ignore[arg-type]

    _run(w, m, move)
    assert w.arms.state("left").q_rad == pytest.approx(goal["left"], abs=0.01)
    assert m.arms.q_target("left") == goal["left"]  # the mission's goal, not the trimmed command
    assert w.arms._goal["left"][0][1] == pytest.approx(-0.3 + 0.02, abs=0.005)


def test_move_joints_still_times_out_on_a_joint_held_far_off(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w, m = _in_air(vehicle, mission)
    w.arms.sag_rad["left"] = (0.0, -0.2, 0.0)  # an obstacle: more than any trim

    async def move() -> None:
        await w.arms.enable()
        await m.arms.move_joints({"left": (-1.0472, -0.3, -1.6)}, timeout_s=5.0, tol_rad=0.01)

    assert isinstance(_raised(w, m, move), TimeoutError)


@pytest.mark.parametrize("on", [False, True])
def test_preflight_takes_the_level_bias_from_the_pad_when_configured(
    vehicle: VehicleConfig, mission: MissionConfig, on: bool
) -> None:
    surface = mission.surface.model_copy(update={"level_from_ground": on})
    cfg = mission.model_copy(update={"surface": surface})
    w, m = _setup(vehicle, cfg)
    bias = euler_to_quat(math.radians(0.8), math.radians(-1.5), 0.0)
    w.flight.level_bias_q = bias
    w.flight.yaw_rad = math.radians(30.0)
    _run(w, m, lambda: phases.preflight(m.io, m.arms, m.pipeline, cfg))
    # In the air, tilted: the estimate is the true attitude times the bias; the mission takes it out.
    true_q = euler_to_quat(math.radians(3.0), math.radians(2.0), math.radians(75.0))
    got = m.io.attitude(quat_mul(true_q, bias))
    if on:
        assert got == pytest.approx(true_q, abs=1e-9)
    else:
        assert m.io.level_q == (1.0, 0.0, 0.0, 0.0) and got == quat_mul(true_q, bias)


def _align_and_set_arms(
    vehicle: VehicleConfig, mission: MissionConfig, in_flight: bool
) -> tuple[tuple[float, float, float], float]:
    """Where the vehicle was when the landing pose was first commanded, and how long set_arms then took."""
    from uamflight.model.landing import LandingPlan

    cfg = mission.model_copy(
        update={"landing": mission.landing.model_copy(update={"set_arms_in_flight": in_flight})}
    )
    w, m = _in_air(vehicle, cfg)
    m.io.checks.offboard_started()
    q_land = {s: tuple(cfg.probing.pose_q_rad[s]) for s in ("right", "left")}  # a valid pair of poses
    lp = LandingPlan(
        approach_ned_m=(2.0, 0.5, -1.6), touchdown_ned_m=(2.0, 0.5, -0.8), yaw_rad=0.5,
        ee_body_m={"right": (0.18, 0.45, 0.3), "left": (0.18, -0.45, 0.3)}, q_rad=q_land,
        incline_deg=20.0, heading_deg=30.0, ee_forward_used_m=0.18,
    )  # fmt: skip
    where: list[tuple[float, float, float]] = []
    command = w.arms.command

    def watch(side: str, q_rad: tuple[float, float, float], speed_rad_s: float) -> None:
        if q_rad == q_land[side] and not where:
            where.append(w.flight.pos_ned_m)
        command(side, q_rad, speed_rad_s)  # type: ignore[arg-type]

    w.arms.command = watch  # type: ignore[assignment, method-assign]
    t0: list[float] = []

    async def align_then_arms() -> None:
        await w.arms.enable()
        await phases.align(m.io, m.arms, cfg, lp)
        t0.append(w.clock.now())
        await phases.set_arms(m.arms, cfg, lp)

    _run(w, m, align_then_arms)
    for s in ("right", "left"):
        assert m.arms.q_rad(s) == pytest.approx(q_land[s], abs=0.011)  # type: ignore[arg-type]
    return where[0], w.clock.now() - t0[0]


def test_the_arms_swing_to_the_landing_pose_on_the_align_s_last_leg(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    """set_arms_in_flight: the landing pose is commanded once the vehicle is over the centroid at the
    approach height (not while it climbs or crosses), and set_arms has less left to wait; off: after."""
    (north, east, down), in_flight_s = _align_and_set_arms(vehicle, mission, True)
    assert (north, east) == pytest.approx((2.0, 0.5), abs=0.06) and down == pytest.approx(-1.6, abs=0.06)
    (north, east, down), after_s = _align_and_set_arms(vehicle, mission, False)
    assert (north, east) == pytest.approx((2.0, 0.5), abs=0.02) and down == pytest.approx(-1.6, abs=0.02)
    assert in_flight_s < after_s - 0.5
