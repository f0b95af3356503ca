"""The servo-load channel (model.load): its arm model against independent physics, the detector, the
confirmation, and the pipeline's plumbing of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import load_mission, load_vehicle
from uamflight.config.load_detector import LoadDetectorConfig
from uamflight.model.arm import chain_point_and_velocity, jacobian
from uamflight.model.load import GRAVITY_M_S2, ArmLoadModel, LoadChannel, LoadEvent, gravity_body, to_body
from uamflight.model.load_confirm import LoadConfirmer
from uamflight.model.pipeline import ContactPipeline, probe_direction

VEHICLE = load_vehicle()
ARM = VEHICLE.arms["right"]
MISSION = load_mission()
D = probe_direction(MISSION.probing, "right")
Q0 = (2.2, 0.05, 1.0)  # a probing pose of the right arm
G = (0.0, 0.0, GRAVITY_M_S2)
TPA = [s.gear_ratio * s.torque_per_amp_nm_a for s in ARM.servos]


def _links(q: tuple[float, float, float]) -> list[np.ndarray]:
    L1, L2, L3 = ARM.link_lengths_m
    parts = ((0.5 * L1, 0.0, 0.0), (L1, 0.5 * L2, 0.0), (L1, L2, 0.5 * L3))
    return [np.array(chain_point_and_velocity(q, (0.0, 0.0, 0.0), *p)[0]) for p in parts]


def _generalized(q: tuple[float, float, float], field) -> np.ndarray:  # type: ignore[no-untyped-def]
    """sum_i m_i field(p_i) . d p_i / d q_k by central differences of the link midpoints."""
    out = np.zeros(3)
    h = 1e-6
    for k in range(3):
        qp, qm = list(q), list(q)
        qp[k] += h
        qm[k] -= h
        for m, p, pp, pm in zip(
            ARM.link_masses_kg, _links(q), _links(tuple(qp)), _links(tuple(qm)), strict=True
        ):
            out[k] += m * field(p) @ ((pp - pm) / (2 * h))
    return out


def _currents_for(q: tuple[float, float, float], force_body_n: np.ndarray, field_q: np.ndarray) -> tuple:
    """The motor currents that hold the arm still against the field's torques and a tip force."""
    tau_motor = -field_q - jacobian(np.array(q), ARM).T @ force_body_n
    return tuple(float(t / k) for t, k in zip(tau_motor, TPA, strict=True))


def test_weight_torques_match_finite_differences_of_the_links() -> None:
    model = ArmLoadModel(ARM)
    g = gravity_body((0.98, 0.1, -0.15, 0.05))
    r, _, expected, _ = model.terms(Q0, (0.0, 0.0, 0.0), g, D)  # type: ignore[misc]
    want = _generalized(Q0, lambda p: np.array(g))
    assert r == pytest.approx(tuple(want), abs=1e-6)
    # The current a servo needs to hold the arm is minus that over its torque factor.
    assert expected == pytest.approx(tuple(-want / np.array(TPA)), abs=1e-6)


def test_angular_acceleration_loads_the_joints_through_the_links_inertia() -> None:
    model = ArmLoadModel(ARM)
    alpha = np.array([12.0, -3.0, 5.0])
    r, *_ = model.terms(Q0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), D, tuple(alpha))  # type: ignore[misc]
    want = _generalized(Q0, lambda p: -np.cross(alpha, p))
    assert r == pytest.approx(tuple(want), abs=1e-6)
    # About the pivot axis (body x) that is minus the links' moment of inertia about x times alpha_x.
    r_x, *_ = model.terms(Q0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), D, (1.0, 0.0, 0.0))  # type: ignore[misc]
    inertia_x = sum(m * (p[1] ** 2 + p[2] ** 2) for m, p in zip(ARM.link_masses_kg, _links(Q0), strict=True))
    assert r_x[0] == pytest.approx(-inertia_x, rel=1e-9)


@pytest.mark.parametrize("push_n", [0.5, 3.0])
def test_a_push_back_along_the_stroke_is_read_in_newtons(push_n: float) -> None:
    model = ArmLoadModel(ARM)
    field = _generalized(Q0, lambda p: np.array(G))
    cur = _currents_for(Q0, -push_n * np.array(D), field)
    r, w, _, p_e = model.terms(Q0, cur, G, D)  # type: ignore[misc]
    assert float(np.dot(w, r)) == pytest.approx(push_n, rel=1e-6)
    assert p_e == pytest.approx(tuple(chain_point_and_velocity(Q0, (0, 0, 0), *ARM.link_lengths_m)[0]))


def test_to_body_is_the_rotation_transposed() -> None:
    from uamflight.model.frames import quat_to_matrix

    q = np.array([0.9, 0.2, -0.3, 0.1])
    q = tuple(q / np.linalg.norm(q))
    v = (1.0, -2.0, 3.0)
    assert to_body(q, v) == pytest.approx(tuple(quat_to_matrix(q).T @ np.array(v)))


class _Arm:
    """A right arm on a stroke: free air for a while, then the roof pushes back (N/s ramp)."""

    def __init__(self, cfg: LoadDetectorConfig, noise_a: float = 0.01, seed: int = 1) -> None:
        self.ch = LoadChannel("right", ARM, cfg)
        self.rng = np.random.default_rng(seed)
        self.noise_a = noise_a
        self.field = _generalized(Q0, lambda p: np.array(G))

    def sample(self, push_n: float, spike: tuple[int, float] | None = None) -> tuple[float, float, float]:
        cur = np.array(_currents_for(Q0, -push_n * np.array(D), self.field))
        cur += self.rng.normal(0.0, self.noise_a, 3)
        if spike is not None:
            cur[spike[0]] += spike[1]
        return (float(cur[0]), float(cur[1]), float(cur[2]))

    def run(self, pushes: list[float], spikes: dict[int, tuple[int, float]] | None = None) -> list[LoadEvent]:
        self.ch.arm(0.0, D)
        events = []
        for n, f in enumerate(pushes):
            ev = self.ch.update(0.01 * n, Q0, self.sample(f, (spikes or {}).get(n)), G)
            if ev is not None:
                events.append(ev)
        return events


def test_free_air_gives_no_event_and_a_press_is_found_soon_after_the_threshold() -> None:
    cfg = LoadDetectorConfig()
    arm = _Arm(cfg)
    free = [0.0] * 200  # 2 s of free air (the bias is learned at 0.1-0.3 s)
    ramp = [2.0 * 0.01 * k for k in range(100)]  # then 2 N/s
    events = arm.run(free + ramp)
    assert len(events) == 1
    ev = events[0]
    crossing_s = 2.0 + cfg.threshold_n / 2.0
    # Median of 5, mean of 4, 3 in a row: a few bus samples after the true crossing.
    assert crossing_s - 0.02 <= ev.t_s <= crossing_s + 0.1
    # The force it reports is the filtered one: the true force ~3.5 samples earlier (median 2, mean 1.5).
    assert ev.force_n == pytest.approx(2.0 * (ev.t_s - 2.035), abs=0.08)
    assert ev.side == "right" and ev.onset_t_s <= ev.t_s
    assert arm.ch.fault == ""


def test_current_spikes_are_not_a_load_and_do_not_walk_the_bias() -> None:
    arm = _Arm(LoadDetectorConfig())
    n = 3000
    rng = np.random.default_rng(7)
    spikes: dict[int, tuple[int, float]] = {}
    # 5 Hz of 2 A on the pivot, the bias window included, never more than two among five samples.
    for k in range(15, n - 20, 20):
        spikes[k + int(rng.integers(0, 10))] = (0, 2.0)  # one-signed: a bias that took them would drift
    spikes[2000] = spikes[2001] = (0, 2.0)  # two in a row
    spikes = {k: v for k, v in spikes.items() if not 1995 < k < 2000 and not 2001 < k < 2006}
    assert arm.run([0.0] * n, spikes) == []
    assert abs(arm.ch.force_n) < 0.15


def test_a_servo_reading_zero_amperes_turns_the_channel_off() -> None:
    cfg = LoadDetectorConfig()
    ch = LoadChannel("right", ARM, cfg)
    ch.arm(0.0, D)
    field = _generalized(Q0, lambda p: np.array(G))
    good = _currents_for(Q0, np.zeros(3), field)
    for n in range(100):
        assert ch.update(0.01 * n, Q0, good, G) is None
    assert ch.listening
    dead = (0.0, good[1], good[2])  # the pivot's current sense dies: that is a step of its whole load
    for n in range(100, 110):
        assert ch.update(0.01 * n, Q0, dead, G) is None
    assert ch.fault == "current_stuck" and not ch.listening
    # Dead from the start: the free-air load is the pivot's whole weight torque, beyond max_bias_n.
    ch.arm(2.0, D)
    for n in range(200, 260):
        assert ch.update(0.01 * n, Q0, dead, G) is None
    assert ch.fault in ("current_stuck", "bias_implausible")


def _event(t_s: float = 1.0, force_n: float = 0.5) -> LoadEvent:
    p_e = tuple(chain_point_and_velocity(Q0, (0, 0, 0), *ARM.link_lengths_m)[0])
    return LoadEvent("right", t_s, t_s - 0.03, force_n, p_e, Q0)  # type: ignore[arg-type]


def _moment(ev: LoadEvent, force_n: float) -> tuple[float, float, float]:
    m = np.cross(np.array(ev.p_e_body_m), -np.array(D)) * force_n
    return (float(m[0]), float(m[1]), float(m[2]))


@pytest.mark.parametrize(
    ("forces", "torque_scale", "live", "verdict", "why"),
    [
        ("press", 0.8, True, True, ""),
        ("press", 0.0, False, True, ""),  # the gyro is silent: the load channel stands alone
        ("press", -0.8, True, False, "load_torque_disagrees"),  # the body turned the other way
        ("press", 0.1, True, False, "load_torque_disagrees"),
        ("knock", 0.8, True, False, "load_decayed"),
        ("press", 0.0, "lost", False, "load_gyro_lost"),  # it streamed in this stroke: the autopilot went
    ],
)
def test_the_confirmation_wants_a_lasting_load_the_body_feels(
    forces: str, torque_scale: float, live: bool | str, verdict: bool, why: str
) -> None:
    cfg = LoadDetectorConfig()
    conf = LoadConfirmer(cfg)
    ev = _event()
    conf.start(ev, D)
    t = ev.t_s
    while conf.pending:
        t += 0.01
        f = (
            ev.force_n + 2.0 * (t - ev.t_s)
            if forces == "press"
            else ev.force_n * math.exp(-(t - ev.t_s) / 0.03)
        )
        tau = tuple(torque_scale * v for v in _moment(ev, f))
        conf.update(t, f, tau, live is True, gyro_lost=live == "lost")  # type: ignore[arg-type]
    assert conf.verdict is verdict and conf.why == why
    assert conf.decided_t_s == pytest.approx(ev.t_s + cfg.confirm_s, abs=0.011)


def test_the_pipeline_runs_the_channel_only_during_a_stroke_and_judges_its_event() -> None:
    pipe = ContactPipeline(VEHICLE, MISSION)
    assert pipe.load is not None and not pipe.load_armed
    field = _generalized(Q0, lambda p: np.array(G))
    left_q = (-2.2, 0.0, -1.0)
    left_i = (0.0, 0.0, 0.0)
    assert pipe.on_currents(0.0, Q0, _currents_for(Q0, np.zeros(3), field), left_q, left_i) == (None, None)
    pipe.arm_load(0.0, "right", D)
    pipe.set_pose(0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    ev_seen, verdicts = None, []
    for n in range(1, 200):
        t = 0.01 * n
        push = 0.0 if t < 1.0 else 2.0 * (t - 1.0)
        ev, verdict = pipe.on_currents(t, Q0, _currents_for(Q0, -push * np.array(D), field), left_q, left_i)
        ev_seen = ev_seen or ev
        if verdict is not None:
            verdicts.append(verdict)
    assert ev_seen is not None and ev_seen.side == "right"
    # The gyro is silent here (no on_gyro): confirmed on the load alone.
    assert verdicts == [True] and pipe.load_verdict(ev_seen) is True
    pipe.end_load("right")
    assert not pipe.load_armed
    off = MISSION.model_copy(update={"load_detector": LoadDetectorConfig(enabled=False)})
    assert ContactPipeline(VEHICLE, off).load is None


def test_a_gyro_that_stops_during_the_stroke_leaves_no_load_contact() -> None:
    """The wire campaign's autopilot reboot: the gyro and the motors stop at once, the falling vehicle's
    arms lose their weight, and that reads as a load. A gyro that streamed during this stroke and then
    fell silent is the autopilot gone, not a gyro fault: the load event is rejected."""
    pipe = ContactPipeline(VEHICLE, MISSION)
    field = _generalized(Q0, lambda p: np.array(G))
    left_q, left_i = (-2.2, 0.0, -1.0), (0.0, 0.0, 0.0)
    pipe.arm_load(0.0, "right", D)
    pipe.set_pose(0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    ev_seen, verdicts = None, []
    for n in range(1, 200):
        t = 0.01 * n
        if t < 0.95:
            pipe.on_gyro(t, 0.0, 0.0, 0.0)
        push = 0.0 if t < 1.0 else 2.0 * (t - 1.0)
        ev, verdict = pipe.on_currents(t, Q0, _currents_for(Q0, -push * np.array(D), field), left_q, left_i)
        ev_seen = ev_seen or ev
        if verdict is not None:
            verdicts.append(verdict)
    assert ev_seen is not None and verdicts == [False]
    assert pipe.load_confirmer.why == "load_gyro_lost"


@pytest.mark.parametrize("inertia", ["full", "angular"])
def test_a_gust_that_accelerates_the_vehicle_is_no_push_with_the_linear_inertia(inertia: str) -> None:
    """A gust during a stroke in free air: 8 N for 2 s, ~2.7 m/s^2 on this vehicle, here downward (along
    the stroke: the case that looks most like a touch). The stroking arm's joints feel gravity less that
    acceleration, lighter, as if the end-effector were pushed up. With `inertia: full` the model expects
    it; with `angular` alone it reads as a push (faults.yaml gust-005 at 0.1 m/s, sideways: a false
    contact, the plane 15.6 deg off)."""
    lc = MISSION.load_detector.model_copy(update={"inertia": inertia})
    pipe = ContactPipeline(VEHICLE, MISSION.model_copy(update={"load_detector": lc}))
    left_q, left_i = (-2.2, 0.0, -1.0), (0.0, 0.0, 0.0)
    level = (1.0, 0.0, 0.0, 0.0)
    pipe.arm_load(0.0, "right", D)
    events = []
    for n in range(1, 400):
        t = 0.01 * n
        a_down = 2.7 if 1.0 <= t < 3.0 else 0.0
        v_down = 2.7 * min(max(t - 1.0, 0.0), 2.0)
        pipe.set_pose(t, (0.0, 0.0, -1.0), (0.0, 0.0, v_down), level)
        pipe.on_gyro(t, 0.0, 0.0, 0.0)
        field = _generalized(Q0, lambda p, a=a_down: np.array((0.0, 0.0, GRAVITY_M_S2 - a)))  # type: ignore[misc]
        ev, _ = pipe.on_currents(t, Q0, _currents_for(Q0, np.zeros(3), field), left_q, left_i)
        if ev is not None:
            events.append(ev)
    assert (events == []) is (inertia == "full"), events


def test_a_confirmed_event_is_kept_for_the_mission_when_the_press_fires_again_at_once() -> None:
    """The bus samples at 100 Hz, the mission reads verdicts at 50 Hz. A press that dipped near the end of
    its window (still confirmed) fires again 30 ms after the verdict: that event must not replace the
    confirmed one before the mission has read it (faults.yaml false-contact-active lost its contact so,
    and its exact replay, which takes a verdict on the sample, did not)."""
    pipe = ContactPipeline(VEHICLE, MISSION)
    field = _generalized(Q0, lambda p: np.array(G))
    left_q, left_i = (-2.2, 0.0, -1.0), (0.0, 0.0, 0.0)
    pipe.arm_load(0.0, "right", D)
    pipe.set_pose(0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    events, verdicts = [], []
    for n in range(1, 140):
        t = 0.01 * n
        push = 1.5 if t >= 1.0 and not 1.23 <= t < 1.28 else 0.0
        ev, verdict = pipe.on_currents(t, Q0, _currents_for(Q0, -push * np.array(D), field), left_q, left_i)
        if ev is not None:
            events.append(ev)
        if verdict is not None:
            verdicts.append((round(t, 2), verdict))
    assert verdicts == [(1.3, True)] and len(events) == 1
    assert pipe.load_verdict(events[0]) is True  # read 90 ms after the verdict
    # The next stroke starts afresh.
    pipe.arm_load(1.5, "right", D)
    assert pipe.load_verdict(events[0]) is False
