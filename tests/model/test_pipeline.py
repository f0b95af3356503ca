"""The one contact pipeline (uamflight.model.pipeline / registration / blocked) on synthetic streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.errors import DegenerateGeometryError
from uamflight.model.arm import forward_kinematics
from uamflight.model.blocked import BlockedChannel
from uamflight.model.contact import ContactEvent
from uamflight.model.frames import quat_to_matrix
from uamflight.model.pipeline import ContactPipeline, probe_direction
from uamflight.model.registration import (
    Contact,
    Rejection,
    estimate_plane,
    register_blocked,
    register_contact,
)
from uamflight.model.rotors import allocation_matrix

DT = 0.004  # 250 Hz gyro
Q = {"right": (1.047, 0.4, 1.6), "left": (-1.047, 0.4, -1.6)}
STILL = (0.0, 0.0, 0.0)
LEVEL = (1.0, 0.0, 0.0, 0.0)


def _motors_for(vehicle: VehicleConfig, tau_ext_nm: np.ndarray) -> tuple[float, ...]:
    """Motor commands whose moment the (still) body does not feel: an external torque tau_ext holds it."""
    N = allocation_matrix(vehicle)
    k = vehicle.thrust.thrust_per_command_n
    A = N[[2, 3, 4, 5]]
    f = np.linalg.solve(A, A @ (k * np.full(4, 0.5)) + np.concatenate([[0.0], -tau_ext_nm]))
    return tuple(float(v) for v in f / k)


def _run(
    vehicle: VehicleConfig, cfg: MissionConfig, push_s: tuple[float, float], tau_nm: float = 0.8
) -> tuple[ContactPipeline, list[tuple[float, tuple]]]:
    """4 s of still hover; an external roll torque during push_s; the detector armed at 0.5 s."""
    pipe = ContactPipeline(vehicle, cfg)
    pipe.set_arms(0.0, Q["right"], STILL, Q["left"], STILL)
    hover = _motors_for(vehicle, np.zeros(3))
    push = _motors_for(vehicle, np.array([tau_nm, 0.0, 0.0]))
    steps = []
    for i in range(1000):
        t = i * DT
        if i == 125:
            pipe.arm(t)
        if i % 4 == 0:
            pipe.set_motors(t, push if push_s[0] <= t < push_s[1] else hover)
        steps.append((t, pipe.on_gyro(t, 0.0, 0.0, 0.0)))
    return pipe, steps


def test_a_persisting_torque_is_detected_once_and_confirmed(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    pipe, steps = _run(vehicle, mission, (1.0, 4.0))
    events = [(t, s[2]) for t, s in steps if s[2] is not None]
    verdicts = [(t, s[3]) for t, s in steps if s[3] is not None]
    assert len(events) == 1 and 1.0 < events[0][0] < 1.2
    ev = events[0][1]
    assert ev.tau_nm[0] > mission.detector.threshold_nm
    assert len(verdicts) == 1 and verdicts[0][1] is True
    assert verdicts[0][0] == pytest.approx(ev.t_s + mission.probing.confirm_s, abs=2 * DT)
    assert pipe.verdict(ev) is True and pipe.confirmer.decided_t_s == verdicts[0][0]
    assert all(s[0] for _, s in steps) and pipe.samples == 1000
    assert pipe.tau_nm == steps[-1][1][1]


def test_an_impulse_is_detected_but_not_confirmed(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    pipe, steps = _run(vehicle, mission, (1.0, 1.1), tau_nm=1.5)
    events = [s[2] for _, s in steps if s[2] is not None]
    verdicts = [s[3] for _, s in steps if s[3] is not None]
    assert len(events) == 1 and verdicts == [False]
    assert pipe.verdict(events[0]) is False


def test_nothing_counts_before_arming_and_disarming_cancels_the_verdict(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    _, steps = _run(vehicle, mission, (0.02, 0.15))  # over (and decayed) before the arming at 0.5 s
    assert [s for _, s in steps if s[2] is not None] == []
    pipe = ContactPipeline(vehicle, mission)
    pipe.set_arms(0.0, Q["right"], STILL, Q["left"], STILL)
    pipe.set_motors(0.0, _motors_for(vehicle, np.array([0.8, 0.0, 0.0])))
    pipe.arm(0.0)
    ev = None
    for i in range(100):
        ev = ev or pipe.on_gyro(i * DT, 0.0, 0.0, 0.0)[2]
    assert ev is not None and pipe.verdict(ev) is None and pipe.confirmer.pending
    pipe.disarm()
    assert pipe.verdict(ev) is False and not pipe.confirmer.pending and not pipe.armed


def test_a_gyro_spike_reaches_nothing(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    pipe = ContactPipeline(vehicle, mission)
    pipe.set_motors(0.0, _motors_for(vehicle, np.zeros(3)))
    pipe.set_arms(0.0, Q["right"], STILL, Q["left"], STILL)
    pipe.arm(0.0)
    for i in range(50):
        pipe.on_gyro(i * DT, 0.0, 0.0, 0.0)
    before = pipe.tau_nm
    kept, tau, ev, verdict = pipe.on_gyro(50 * DT, 10.0, 0.0, 0.0)
    assert (kept, tau, ev, verdict) == (False, before, None, None)
    assert pipe.counters()["gyro_dropped"] == 1 and pipe.counters()["gyro_samples"] == 51


def test_probe_direction_is_unit_and_mirrored_for_the_left_arm(mission: MissionConfig) -> None:
    r, left = probe_direction(mission.probing, "right"), probe_direction(mission.probing, "left")
    assert math.hypot(*r) == pytest.approx(1.0) and math.hypot(*left) == pytest.approx(1.0)
    assert left == pytest.approx((r[0], -r[1], r[2]))
    assert r[1] != 0.0  # else the mirror would not show


def test_probe_direction_is_the_same_for_both_arms_without_the_mirror(mission: MissionConfig) -> None:
    same = mission.probing.model_copy(update={"mirror_left": False})
    assert (
        probe_direction(same, "left")
        == probe_direction(same, "right")
        == probe_direction(mission.probing, "right")
    )


def _event_of(side: str, vehicle: VehicleConfig, mission: MissionConfig) -> ContactEvent:
    """The torque of a touch on a still `side` end-effector: its virtual moment p_e x (-probing dir)."""
    p_e = forward_kinematics(Q[side], vehicle.arms[side])
    tau = np.cross(p_e, -np.asarray(probe_direction(mission.probing, side)))  # type: ignore[arg-type]
    return ContactEvent(2.0, 1.9, (float(tau[0]), float(tau[1]), float(tau[2])), "x")


JOINTS = {s: (Q[s], STILL) for s in ("right", "left")}


def test_register_contact_localizes_to_the_touching_arm(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    pos = (1.0, 2.0, -1.5)
    q_wxyz = (math.cos(0.2), 0.0, 0.0, math.sin(0.2))  # yawed 23 deg
    for side in ("right", "left"):
        ev = _event_of(side, vehicle, mission)
        got = register_contact(ev, JOINTS, pos, q_wxyz, vehicle, mission, [side], [])
        assert isinstance(got, Contact), got
        p_e = forward_kinematics(Q[side], vehicle.arms[side])
        assert got.arm == side and got.method == "torque" and got.angle_deg < 1e-4
        assert got.point_world_m == pytest.approx(tuple(np.asarray(pos) + quat_to_matrix(q_wxyz) @ p_e))
        assert (got.t_s, got.onset_t_s, got.tau_nm) == (ev.t_s, ev.onset_t_s, ev.tau_nm)


def test_register_contact_rejections(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    ev = _event_of("left", vehicle, mission)
    pos = (0.0, 0.0, -1.0)

    def why(*args: object) -> str:
        got = register_contact(*args)  # type: ignore[arg-type]
        assert isinstance(got, Rejection)
        return got.why

    assert why(ev, None, pos, LEVEL, vehicle, mission, ["left"], []) == "no_joint_state"
    odd = ContactEvent(2.0, 1.9, (0.0, 0.0, 0.5), "z")  # pure yaw: no arm's virtual moment
    assert why(odd, JOINTS, pos, LEVEL, vehicle, mission, ["left"], []) == "unlocalized"
    assert why(ev, JOINTS, pos, LEVEL, vehicle, mission, ["right"], []) == "inactive_arm_left"
    here = register_contact(ev, JOINTS, pos, LEVEL, vehicle, mission, ["left"], [])
    assert isinstance(here, Contact)
    near = (
        here.point_world_m[0] + 0.5 * mission.localization.min_point_separation_m,
        *here.point_world_m[1:],
    )
    assert why(ev, JOINTS, pos, LEVEL, vehicle, mission, ["left"], [near]) == "too_close_to_previous"


def test_register_blocked_keeps_the_separation(mission: MissionConfig) -> None:
    p = (1.0, 0.0, -1.0)
    c = register_blocked("right", 5.0, 4.5, p, (0.0, 0.4, 0.3), (0.1, 0.0, 0.0), mission, [])
    assert c is not None and c.method == "blocked" and c.angle_deg == -1.0 and c.onset_t_s == 4.5
    assert register_blocked("right", 5.0, 4.5, p, (0.0, 0.4, 0.3), (0.1, 0.0, 0.0), mission, [p]) is None


def test_estimate_plane_two_points_use_the_horizontal_body_x_axis_and_the_radius_shift() -> None:
    slope = math.radians(20.0)  # the roof falls towards east; the body x axis (north) lies in it
    a, b = (0.0, -0.5, -1.0 - 0.5 * math.tan(slope)), (0.0, 0.5, -1.0 + 0.5 * math.tan(slope))
    pitched = (math.cos(0.3), 0.0, -math.sin(0.3))  # the vehicle's x axis, 17 deg nose up
    plane = estimate_plane([a, b], [0.02, 0.02], pitched)
    assert plane.incline_deg == pytest.approx(20.0)
    assert plane.normal[0] == pytest.approx(0.0, abs=1e-12)
    c = np.add(a, b) / 2 - 0.02 * np.asarray(plane.normal)  # one radius down along -normal
    assert plane.centroid_ned_m == pytest.approx(tuple(c))


def test_estimate_plane_three_points_by_svd_and_too_few_raise() -> None:
    pts = [(0.0, 0.0, -1.0), (1.0, 0.0, -1.0), (0.0, 1.0, -1.0 + math.tan(math.radians(10.0)))]
    plane = estimate_plane(pts, [0.01, 0.03, 0.02], (0.0, 1.0, 0.0))  # the axis plays no part
    assert plane.incline_deg == pytest.approx(10.0) and plane.n_points == 3
    assert plane.centroid_ned_m[2] == pytest.approx(np.mean([p[2] for p in pts]) + 0.02 * -plane.normal[2])
    with pytest.raises(DegenerateGeometryError):
        estimate_plane(pts[:1], [0.02], (1.0, 0.0, 0.0))


def test_the_press_guard_stops_a_stroke_that_presses_however_its_end_effector_moves(
    mission: MissionConfig,
) -> None:
    d = (0.0, 0.6, 0.8)
    limit = mission.probing.max_press_torque_nm
    lag_off = mission.probing.model_copy(update={"blocked_lag_m": 0.0})
    guard = BlockedChannel(lag_off, STILL, d)
    assert guard.enabled
    # Sliding along the roof (never still) with the residual rising: the guard trips above its limit only.
    hits = []
    for k in range(40):
        tau = (-0.1 * k, 0.0, 0.01)
        if guard.update(0.02 * k, (1.0, 0.002 * k, -1.0), (0.0, 0.01 * k, 0.01 * k), tau):
            hits.append(0.1 * k)
    assert hits and hits[0] == pytest.approx(limit, abs=0.11) and guard.pressed
    none = BlockedChannel(lag_off.model_copy(update={"max_press_torque_nm": 0.0}), STILL, d)
    assert not none.enabled and not none.update(0.0, STILL, STILL, (9.0, 9.0, 9.0))


def test_blocked_channel_off_and_its_onset(mission: MissionConfig) -> None:
    d = (0.0, 0.6, 0.8)
    off = BlockedChannel(
        mission.probing.model_copy(update={"blocked_lag_m": 0.0, "max_press_torque_nm": 0.0}), STILL, d
    )
    on = BlockedChannel(mission.probing, STILL, d)
    assert not off.enabled and on.enabled
    w = (1.0, 0.0, -1.0)  # the end-effector stands still in the world while the arm extends 1 cm per tick
    hits = []
    for k in range(40):
        ext = 0.01 * k
        p_b = (0.0, ext * d[1], ext * d[2])
        assert not off.update(0.02 * k, w, p_b)
        if on.update(0.02 * k, w, p_b):
            hits.append(0.02 * k)
    need = max(mission.probing.blocked_hold_s, mission.probing.blocked_lag_m / 0.01 * 0.02)
    assert hits and hits[0] == pytest.approx(need, abs=0.021) and on.still_since_s == 0.0
