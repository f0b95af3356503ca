"""`uamflight bench observer`: per-sample cost of the contact pipeline (`model.pipeline.ContactPipeline`:
spike filter + observer + detector + confirmer), and the replay rate.

Inputs look like probing in hover: gyro at 250 Hz with the real vehicle's sample noise, motor commands
and arm states at 100 Hz (held in between), arm compensation and the motor-lag model on, detector armed.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from uamflight.config import load_mission, load_vehicle
from uamflight.model.observer import replay
from uamflight.model.pipeline import ContactPipeline

GYRO_HZ = 250.0
INPUT_HZ = 100.0  # motor commands and arm states
GYRO_NOISE_RAD_S = 0.033  # sample-to-sample gyro noise of the real hover log (seed notes)


def _inputs(n: int, seed: int = 0) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / GYRO_HZ + rng.uniform(0.0, 2e-4, n)  # timestamp jitter: dt is never constant
    w = rng.normal(0.0, GYRO_NOISE_RAD_S, (n, 3))
    held = np.floor(t * INPUT_HZ).astype(np.int64)  # index of the latest 100 Hz input sample
    n_in = int(held[-1]) + 1
    u_in = np.clip(0.5 + rng.normal(0.0, 0.02, (n_in, 4)), 0.0, 1.0)
    ti = np.arange(n_in) / INPUT_HZ
    # The right arm advances slowly (probing), the left one holds its pose.
    q_r = np.stack(
        [1.0472 + 0.2 * np.sin(0.3 * ti), 0.05 * np.sin(0.2 * ti), 1.6 + 0.1 * np.cos(0.3 * ti)], 1
    )
    qd_r = np.stack([0.06 * np.cos(0.3 * ti), 0.01 * np.cos(0.2 * ti), -0.03 * np.sin(0.3 * ti)], 1)
    q_l = np.tile([-1.0472, 0.0, -1.6], (n_in, 1))
    qd_l = np.zeros((n_in, 3))
    return {"t": t, "w": w, "held": held, "u": u_in, "arms": (q_r, qd_r, q_l, qd_l)}


def _scalar(n: int, repeats: int) -> dict[str, float]:
    vehicle, mission = load_vehicle(), load_mission()
    d = _inputs(n)
    # The flight's per-sample path, the very object the mission and the exact replay drive.
    if mission.gyro_filter.max_step_rad_s <= 0.0:  # the filter always on here
        on = mission.gyro_filter.model_copy(update={"max_step_rad_s": 1.0, "rereference_after_samples": 3})
        mission = mission.model_copy(update={"gyro_filter": on})
    pipe = ContactPipeline(vehicle, mission)
    obs, det, flt = pipe.observer, pipe.detector, pipe.gyro_filter
    assert flt is not None
    t = d["t"].tolist()
    w = [tuple(r) for r in d["w"].tolist()]
    held = d["held"].tolist()
    u = [tuple(r) for r in d["u"].tolist()]
    q_r, qd_r, q_l, qd_l = ([tuple(r) for r in a.tolist()] for a in d["arms"])
    n_in = len(u)
    # Where the held inputs change: the mission calls the setters there, between gyro samples.
    starts = [i for i in range(n) if i == 0 or held[i] != held[i - 1]]
    segments = [(s, e, held[s]) for s, e in zip(starts, [*starts[1:], n], strict=True)]
    pc = time.perf_counter
    best_both = best_det = best_in = best_flt = math.inf
    taus: list[tuple[float, float, float]] = []
    # Minimum over repeats: the machine is shared, the minimum is the code's cost.
    for _ in range(repeats):
        obs.reset()
        flt.reset()
        pipe.arm(0.0)
        on_gyro, det_upd, acc = pipe.on_gyro, det.update, flt.accept
        set_m, set_a = pipe.set_motors, pipe.set_arms
        a = pc()
        for j in range(n_in):
            set_m(t[0], u[j])
            set_a(t[0], q_r[j], qd_r[j], q_l[j], qd_l[j])
        best_in = min(best_in, (pc() - a) / n_in)
        obs.reset()
        elapsed = 0.0
        taus = []
        for s, e, j in segments:
            set_m(t[s], u[j])
            set_a(t[s], q_r[j], qd_r[j], q_l[j], qd_l[j])
            a = pc()
            for i in range(s, e):
                wx, wy, wz = w[i]
                on_gyro(t[i], wx, wy, wz)
            elapsed += pc() - a
        best_both = min(best_both, elapsed / n)
        det.arm(0.0)
        collect, upd = taus.append, obs.update
        for s, e, j in segments:  # the residuals again, to time the detector alone on them
            set_m(t[s], u[j])
            set_a(t[s], q_r[j], qd_r[j], q_l[j], qd_l[j])
            for i in range(s, e):
                collect(upd(t[i], *w[i]))
        a = pc()
        for i in range(n):
            det_upd(t[i], taus[i])
        best_det = min(best_det, (pc() - a) / n)
        flt.reset()
        a = pc()
        for i in range(n):
            acc(t[i], *w[i])
        best_flt = min(best_flt, (pc() - a) / n)
    both_us, det_us, in_us, flt_us = 1e6 * best_both, 1e6 * best_det, 1e6 * best_in, 1e6 * best_flt
    return {
        "us_per_sample": both_us,
        "observer_us": both_us - det_us - flt_us,
        "detector_us": det_us,
        "gyro_filter_us": flt_us,
        "gyro_filter_dropped": float(flt.dropped),
        "inputs_us_per_call": in_us,
        "us_per_sample_with_inputs": both_us + in_us * n_in / n,
        "max_abs_tau_hat_nm": float(np.max(np.abs(np.asarray(taus)))),
    }


def _replay(n: int) -> dict[str, float]:
    vehicle, mission = load_vehicle(), load_mission()
    d = _inputs(n, seed=1)
    h = d["held"]
    u = d["u"][h]
    arms = tuple(a[h] for a in d["arms"])
    runs = []
    for _ in range(5):
        a = time.perf_counter()
        out = replay(vehicle, mission.observer, d["t"], d["w"], u, arms)
        runs.append(time.perf_counter() - a)
    if not np.all(np.isfinite(out)):
        raise RuntimeError("replay produced non-finite values")
    return {
        "replay_samples_per_s": n / min(runs),
        "replay_cold_samples_per_s": n / runs[0],
        "replay_n": float(n),
    }


def run_bench(args: argparse.Namespace) -> int:
    quick = bool(getattr(args, "quick", False))
    n_scalar = 50_000 if quick else 100_000
    n_replay = 200_000 if quick else 1_000_000
    res: dict[str, float | str] = {}
    res.update(_scalar(n_scalar, 3 if quick else 5))
    res.update(_replay(n_replay))
    res["scalar_n"] = float(n_scalar)
    res["target_us_per_sample"] = 3.0
    res["target_replay_samples_per_s"] = 1e6
    if getattr(args, "json", False):
        print(json.dumps(res))
        return 0
    rows = [
        ("filter + observer + detector", f"{res['us_per_sample']:.2f} us/sample", "target <= 3"),
        ("  RateStepFilter.accept", f"{res['gyro_filter_us']:.2f} us", ""),
        ("  observer.update", f"{res['observer_us']:.2f} us", ""),
        ("  detector.update", f"{res['detector_us']:.2f} us", ""),
        ("set_motors + set_arms (100 Hz)", f"{res['inputs_us_per_call']:.2f} us/call", ""),
        ("max |tau_hat| seen (hover noise)", f"{res['max_abs_tau_hat_nm']:.3f} N m", ""),
        ("all of it per gyro sample", f"{res['us_per_sample_with_inputs']:.2f} us/sample", ""),
        ("replay (vectorized)", f"{float(res['replay_samples_per_s']) / 1e6:.2f} M samples/s", "target >= 1"),
        ("replay, first (cold) run", f"{float(res['replay_cold_samples_per_s']) / 1e6:.2f} M samples/s", ""),
    ]
    width = max(len(r[0]) for r in rows)
    for name, val, note in rows:
        print(f"{name:<{width}}  {val:>22}  {note}")
    if not math.isfinite(float(res["us_per_sample"])):
        return 1
    return 0
