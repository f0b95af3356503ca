"""Contact detector state machine, and arm localization on 1000 randomized contacts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.config import DetectorConfig, load_mission, load_vehicle
from uamflight.model.arm import forward_kinematics, jacobian
from uamflight.model.contact import (
    ContactConfirmer,
    ContactDetector,
    ContactEvent,
    contact_point_world,
    localize,
)
from uamflight.model.frames import euler_to_matrix

VEHICLE = load_vehicle()
MISSION = load_mission()
DT = 0.004


def _feed(det: ContactDetector, t0: float, levels: list[float], axis: int = 0) -> list[tuple[int, float]]:
    """Feed a sequence of torque levels on one axis; return (index, onset) of the events."""
    out = []
    for i, v in enumerate(levels):
        tau = [0.0, 0.0, 0.0]
        tau[axis] = v
        ev = det.update(t0 + i * DT, (tau[0], tau[1], tau[2]))
        if ev is not None:
            out.append((i, ev.onset_t_s))
    return out


def _det(**kw: object) -> ContactDetector:
    d = ContactDetector(DetectorConfig(**kw))  # type: ignore[arg-type]
    d.arm(0.0)
    return d


def test_min_duration_and_hysteresis() -> None:
    d = _det(threshold_nm=0.4, hysteresis_nm=0.1, min_duration_s=0.01, refractory_s=1.2)
    # Above for 2 samples (8 ms < 10 ms), then below the release level: no event.
    assert _feed(d, 0.0, [0.0, 0.5, 0.5, 0.2, 0.2]) == []
    # Above, a dip into the hysteresis band (0.35 > 0.3) keeps the onset; 12 ms after it, it counts.
    ev = _feed(d, 1.0, [0.0, -0.5, -0.35, -0.45, -0.45, 0.0])
    assert [i for i, _ in ev] == [4]
    assert ev[0][1] == pytest.approx(1.0 + DT)  # onset is the first sample above threshold


def test_refractory_and_release_before_a_new_contact() -> None:
    d = _det(threshold_nm=0.4, hysteresis_nm=0.1, min_duration_s=0.0, refractory_s=1.2)
    n = int(3.0 / DT)
    # Pressing on for 3 s: one event only, even after the refractory time (no release).
    assert len(_feed(d, 0.0, [0.6] * n)) == 1
    d = _det(threshold_nm=0.4, hysteresis_nm=0.1, min_duration_s=0.0, refractory_s=1.2)
    # Bounces: touch, release, touch again after 0.5 s (ignored), after 1.5 s (counted).
    seq = [0.0] * n
    for start in (0.1, 0.6, 1.6):
        for k in range(5):
            seq[int(start / DT) + k] = 0.7
    ev = _feed(d, 0.0, seq)
    assert [round(i * DT, 3) for i, _ in ev] == [0.1, 1.6]


def test_armed_only_when_told() -> None:
    d = ContactDetector(DetectorConfig(min_duration_s=0.0))
    assert not d.armed
    assert _feed(d, 0.0, [1.0] * 5) == []
    d.arm(10.0)
    assert d.armed
    assert _feed(d, 9.9, [1.0] * 5) == []  # samples before the arming time
    assert len(_feed(d, 10.0, [0.0, 1.0])) == 1
    d.disarm()
    assert _feed(d, 20.0, [0.0, 1.0]) == []


def test_axes_and_norm_mode() -> None:
    # Roll only: a pitch torque is not watched.
    assert _feed(_det(min_duration_s=0.0), 0.0, [0.0, 2.0], axis=1) == []
    d = _det(axes=("x", "y"), min_duration_s=0.0)
    assert len(_feed(d, 0.0, [0.0, -2.0], axis=1)) == 1
    d = _det(axes=("x", "y"), mode="norm", threshold_nm=0.4, min_duration_s=0.0)
    assert d.update(0.0, (0.3, 0.3, 5.0)) is not None  # |(0.3, 0.3)| = 0.42 > 0.4, z not watched
    d = _det(axes=("x", "y"), min_duration_s=0.0)
    ev = d.update(0.0, (0.1, -0.5, 0.0))
    assert ev is not None and ev.axis == "y" and ev.tau_nm == (0.1, -0.5, 0.0)
    assert _det(min_duration_s=0.0).update(0.0, (math.nan, 0.0, 0.0)) is None


# --- localization ---------------------------------------------------------------------------------------

PROBE_DIR = {"right": (0.0, -0.2, 1.0), "left": (0.0, 0.2, 1.0)}  # mirrored in y for the left arm
POSE = MISSION.probing.pose_q_rad


def _random_contact(rng: np.random.Generator, side: str):  # type: ignore[no-untyped-def]
    """A reachable end-effector point near the probing workspace, moving along the probing direction."""
    arm = VEHICLE.arms[side]  # type: ignore[index]
    sgn = 1.0 if side == "right" else -1.0
    d = np.asarray(PROBE_DIR[side]) / np.linalg.norm(PROBE_DIR[side])
    while True:
        q = np.array(POSE[side]) + rng.uniform([-0.6, -0.5, -0.5], [0.6, 0.5, 0.25]) * [1.0, 1.0, sgn]
        J = jacobian(q, arm)
        if np.linalg.cond(J) > 50.0:
            continue  # near a singularity no joint rate gives a clean straight probe
        qdot = np.linalg.solve(J, MISSION.probing.speed_m_s * d)
        if np.max(np.abs(qdot)) <= arm.max_joint_speed_rad_s:
            return q, qdot


def _roof_force_body(rng: np.random.Generator, d: np.ndarray) -> np.ndarray:
    """Unit force of a roof on the end-effector: the up-normal of a roof of random incline (0-35 deg) and
    heading under a level vehicle, plus Coulomb friction (mu 0-0.3) against the sliding direction."""
    inc, hdg = math.radians(rng.uniform(0.0, 35.0)), rng.uniform(0.0, 2 * math.pi)
    n = np.array([math.sin(inc) * math.cos(hdg), math.sin(inc) * math.sin(hdg), -math.cos(inc)])
    slide = d - (d @ n) * n
    mu = rng.uniform(0.0, 0.3)
    f = n - (mu * slide / np.linalg.norm(slide) if np.linalg.norm(slide) > 1e-9 else 0.0)
    return np.asarray(f / np.linalg.norm(f))


def _trials(n: int, noise_nm: float, seed: int) -> tuple[int, int, int, list[float]]:
    rng = np.random.default_rng(seed)
    right = wrong = none = 0
    angles: list[float] = []
    cfg = MISSION.localization
    for _ in range(n):
        side = "right" if rng.random() < 0.5 else "left"
        other = "left" if side == "right" else "right"
        q, qdot = _random_contact(rng, side)
        arm = VEHICLE.arms[side]  # type: ignore[index]
        p = forward_kinematics(q, arm)
        f = _roof_force_body(rng, np.asarray(PROBE_DIR[side]) / np.linalg.norm(PROBE_DIR[side]))
        tau = np.cross(p, f)
        # Scale so the roll residual is what a detector at 0.4 N m fires on (0.4-1.2 N m at detection).
        tau *= rng.uniform(0.4, 1.2) / max(abs(tau[0]), 1e-9)
        tau_hat = tau + rng.normal(0.0, noise_nm, 3)
        arms = {side: (tuple(q), tuple(qdot)), other: (POSE[other], (0.0, 0.0, 0.0))}
        loc = localize(tuple(tau_hat), arms, VEHICLE, PROBE_DIR, cfg)  # type: ignore[arg-type]
        if loc.side == side:
            right += 1
            assert loc.p_e_body_m == pytest.approx(tuple(p))
        elif loc.side is None:
            none += 1
        else:
            wrong += 1
        angles.append(loc.angle_deg[side])  # type: ignore[index]
    return right, wrong, none, angles


def test_localization_1000_noiseless_contacts_never_the_wrong_arm() -> None:
    right, wrong, none, angles = _trials(1000, 0.0, seed=1)
    print(f"noiseless: right {right}, wrong {wrong}, unlocalized {none}, worst angle {max(angles):.1f} deg")
    assert wrong == 0
    assert right >= 995


def test_localization_1000_contacts_with_real_hover_noise() -> None:
    # 0.05 N m per axis: the real vehicle's hover residual std at K = 10 (seed notes: 0.06 / 0.05 / 0.03),
    # i.e. gyro noise, vibration and model error together, applied to the estimate at detection time.
    right, wrong, none, angles = _trials(1000, 0.05, seed=2)
    print(
        f"noise 0.05 N m: right {right}, wrong {wrong}, unlocalized {none}, "
        f"p99 angle {np.percentile(angles, 99):.1f} deg"
    )
    assert right >= 995
    assert wrong == 0


def test_localization_uses_motion_then_probing_direction() -> None:
    cfg = MISSION.localization
    q_r, q_l = POSE["right"], POSE["left"]
    p = forward_kinematics(q_r, VEHICLE.arms["right"])
    f = -np.asarray(PROBE_DIR["right"]) / np.linalg.norm(PROBE_DIR["right"])
    tau = tuple(np.cross(p, f))
    still = {"right": (q_r, (0.0, 0.0, 0.0)), "left": (q_l, (0.0, 0.0, 0.0))}
    loc = localize(tau, still, VEHICLE, PROBE_DIR, cfg)  # type: ignore[arg-type]
    assert loc.side == "right" and loc.angle_deg["right"] == pytest.approx(0.0, abs=1e-6)
    # The mirrored torque is the other arm's; a pure yaw torque is neither arm's: unlocalized.
    neg = tuple(-v for v in tau)
    assert localize(neg, still, VEHICLE, PROBE_DIR, cfg).side == "left"  # type: ignore[arg-type]
    yaw_only = localize((0.0, 0.0, 0.5), still, VEHICLE, PROBE_DIR, cfg)  # type: ignore[arg-type]
    assert yaw_only.side is None and yaw_only.p_e_body_m is None
    # Moving sideways (+x): the virtual force follows the motion, not the probing direction.
    qdot = tuple(np.linalg.solve(jacobian(q_r, VEHICLE.arms["right"]), [0.05, 0.0, 0.0]))
    moving = {"right": (q_r, qdot), "left": (q_l, (0.0, 0.0, 0.0))}
    loc = localize(tuple(np.cross(p, [-1.0, 0.0, 0.0])), moving, VEHICLE, PROBE_DIR, cfg)  # type: ignore[arg-type]
    assert loc.side == "right" and loc.f_virtual_body["right"] == pytest.approx((-1.0, 0.0, 0.0))
    assert localize((0.0, 0.0, 0.0), still, VEHICLE, PROBE_DIR, cfg).side is None  # type: ignore[arg-type]


def test_contact_point_world() -> None:
    R = euler_to_matrix(0.1, -0.2, 1.0)
    p = contact_point_world((1.0, 2.0, -1.5), R, (0.1, 0.45, 0.3))
    np.testing.assert_allclose(p, np.array([1.0, 2.0, -1.5]) + R @ np.array([0.1, 0.45, 0.3]), atol=1e-15)
    yaw90 = euler_to_matrix(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(
        contact_point_world((0, 0, 0), yaw90, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0), atol=1e-15
    )


# --- confirmation: a touch the arm keeps pressing on vs an impulse in free air ---------------------------

K = 10.0  # observer gain [1/s]: the residual is K / (s + K) of the external torque


def _residual(ext: np.ndarray, noise_nm: float = 0.0, seed: int = 0) -> np.ndarray:
    """The observer's first-order response to an external roll torque sampled every DT (exact step)."""
    a = math.exp(-K * DT)
    r = np.zeros(len(ext))
    for i in range(1, len(ext)):
        r[i] = a * r[i - 1] + (1.0 - a) * ext[i]
    return r + np.random.default_rng(seed).normal(0.0, noise_nm, len(ext))


def _detect_and_confirm(
    tau_x: np.ndarray, window_s: float = 0.4, fraction: float = 0.4, peak_ratio: float = 0.3
) -> ContactConfirmer:
    """Detector and confirmer as the pipeline runs them, on a roll residual stream."""
    cfg = MISSION.detector
    det = ContactDetector(cfg)
    det.arm(0.0)
    probing = MISSION.probing.model_copy(
        update={"confirm_s": window_s, "confirm_fraction": fraction, "confirm_peak_ratio": peak_ratio}
    )
    conf = ContactConfirmer.from_config(probing, cfg)
    for i, v in enumerate(tau_x):
        t, tau = i * DT, (float(v), 0.0, 0.0)
        ev = det.update(t, tau)
        if conf.pending:
            conf.update(t, tau)
        if ev is not None and conf.event is None:
            conf.start(ev)
    return conf


T = np.arange(int(3.0 / DT)) * DT


def _pulse(start: float, duration: float, nm: float) -> np.ndarray:
    return np.where((start <= T) & (start + duration > T), nm, 0.0)


def test_a_pressing_contact_is_confirmed_at_the_end_of_the_window() -> None:
    # The SITL's real contacts while the arm presses on: the roof's torque grows as the arm pushes the
    # vehicle away (0.3 to 0.5 N m within 0.4 s on the left arm, -0.4 to -1.3 on the right), hover noise.
    for sign in (1.0, -1.0):
        ext = sign * np.clip((T - 1.0) * 1.5, 0.0, None)
        conf = _detect_and_confirm(_residual(ext, noise_nm=0.05, seed=int(sign > 0)))
        assert conf.event is not None and conf.verdict is True
        assert conf.decided_t_s == pytest.approx(conf.event.t_s + 0.4, abs=DT)
        assert conf.tail_mean_nm > 0.4


def test_a_weak_touch_on_a_plateau_is_confirmed_despite_noisy_dips() -> None:
    # The uphill arm on the 45 deg roof: the residual creeps up to the threshold over seconds and stays
    # near 0.25 N m while the arm presses on (SITL: tail means 0.23-0.25 N m); single samples dip below
    # the level (0.16 N m), the mean does not.
    ext = np.clip((T - 0.5) * 0.25, 0.0, 0.25) + _pulse(2.0, 0.1, 0.3)
    r = _residual(ext, noise_nm=0.05, seed=5)
    conf = _detect_and_confirm(r)
    assert conf.event is not None and conf.verdict is True
    assert 0.2 < conf.tail_mean_nm < 0.3
    window = (conf.event.t_s < T) & (conf.event.t_s + 0.4 >= T)
    assert np.min(r[window]) < 0.4 * MISSION.detector.threshold_nm


def test_a_free_air_impulse_is_rejected() -> None:
    # faults.yaml false-contact-active: -1 N m for 0.15 s. Detected ~50 ms after its onset, it peaks at
    # 0.78 N m when it ends; 0.3-0.4 s after the detection it has decayed to ~0.07 N m.
    conf = _detect_and_confirm(_residual(_pulse(1.0, 0.15, -1.0), noise_nm=0.03))
    assert conf.event is not None and conf.event.tau_nm[0] < 0.0
    assert conf.verdict is False and conf.tail_mean_nm < 0.15 and conf.peak_nm > 0.7
    assert conf.decided_t_s == pytest.approx(conf.event.t_s + 0.4, abs=DT)


def test_an_impulse_followed_by_a_swing_of_the_other_sign_is_rejected() -> None:
    # The autopilot's answer to an impulse (SITL: -0.6 N m, then +0.3 N m at 0.45 s): the sign counts.
    conf = _detect_and_confirm(_residual(_pulse(1.0, 0.15, -1.0) + _pulse(1.25, 0.35, 0.8)))
    assert conf.verdict is False and conf.tail_mean_nm < 0.0


def test_a_large_impulse_is_rejected_by_its_decay_from_the_peak() -> None:
    # 3 N m for 0.15 s: 0.3 s after it, the residual is still ~0.29 N m, above the level (0.16), but far
    # below 0.3 x its 2.3 N m peak: the peak ratio rejects it (without it, it would pass).
    assert _detect_and_confirm(_residual(_pulse(1.0, 0.15, 3.0))).verdict is False
    assert _detect_and_confirm(_residual(_pulse(1.0, 0.15, 3.0)), peak_ratio=0.0).verdict is True


def test_longer_impulses_pass_the_window_they_outlast() -> None:
    """What a window separates: an impulse that ends well inside it; one that outlasts it is a contact."""
    for duration, window, expect in ((0.25, 0.4, False), (0.6, 0.4, True), (0.6, 0.8, False)):
        conf = _detect_and_confirm(_residual(_pulse(1.0, duration, 1.0)), window_s=window)
        assert conf.verdict is expect, (duration, window)


def test_no_window_confirms_at_once_and_cancel_forgets() -> None:
    conf = _detect_and_confirm(_residual(np.where(T > 1.0, 0.6, 0.0)), window_s=0.0)
    assert conf.verdict is True and conf.event is not None and conf.decided_t_s == conf.event.t_s
    c = ContactConfirmer(0.4, 0.2)
    c.start(ContactEvent(1.0, 0.99, (0.5, 0.0, 0.0), "x"))
    assert c.pending
    c.update(1.1, (0.5, 0.0, 0.0))
    c.update(1.2, (math.nan, 0.0, 0.0))  # ignored
    assert c.pending and c.verdict is None
    c.cancel()
    assert not c.pending and c.event is None and c.verdict is None


@pytest.mark.parametrize(("tail", "expect"), [((-0.2, 0.2, 5.0), True), ((0.1, 0.1, 0.0), False)])
def test_norm_mode_confirms_on_the_norm(tail: tuple[float, float, float], expect: bool) -> None:
    c = ContactConfirmer(0.4, 0.2, 0.0, (0, 1))
    c.start(ContactEvent(0.0, 0.0, (0.3, -0.3, 0.0), "norm"))
    for k in range(1, 101):  # the sign does not matter, z is not watched: |(-0.2, 0.2)| = 0.28
        c.update(k * DT, tail if k > 75 else (0.3, 0.3, 0.0))
    assert c.verdict is expect


def test_a_residual_already_high_at_a_strokes_start_is_not_its_contact() -> None:
    """The other arm resting on a steep roof (or a manoeuvre's transient) holds the residual above the
    threshold when a stroke begins: armed with `quiet_start`, the detector waits for its release, then a
    new rise counts. Armed without (after a rejected impulse) it fires on the same level."""
    cfg = DetectorConfig(threshold_nm=0.4, hysteresis_nm=0.1, min_duration_s=0.0, refractory_s=1.2)
    d = ContactDetector(cfg)
    d.arm(0.0, quiet_start=True)
    n = int(0.5 / DT)
    assert _feed(d, 0.0, [0.6] * n) == []  # pressing since before the stroke: nothing
    ev = _feed(d, 0.5, [0.2] * 5 + [0.7] * 5)  # released, then this stroke's touch
    assert [i for i, _ in ev] == [5]
    d = ContactDetector(cfg)
    d.arm(0.0)
    assert len(_feed(d, 0.0, [0.6] * n)) == 1
    d = ContactDetector(cfg)
    d.arm(0.0, quiet_start=True)
    assert len(_feed(d, 0.0, [0.0] + [0.6] * n)) == 1  # quiet at the start: the rise counts
