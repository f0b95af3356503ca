"""The pipeline's protections on synthetic gyro streams: the spike filter ahead of the observer, and the
confirmer's verdict on a detected contact (a persisting torque vs an impulse), as the mission reads them."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

import numpy as np
import pytest

from uamflight.config import MissionConfig, VehicleConfig
from uamflight.mission.pipeline import DetectedContact, Pipeline
from uamflight.ports import GyroSample, VehicleState

DT = 0.004
STATE = VehicleState(0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), True, False, "offboard")


@dataclass
class _Flight:
    samples: list[GyroSample]
    clock: _Clock

    async def gyro(self) -> AsyncIterator[GyroSample]:
        for s in self.samples:
            self.clock.t = s.t_s
            yield s

    def state(self) -> VehicleState:
        return STATE


@dataclass
class _Clock:
    t: float = 0.0

    def now(self) -> float:
        return self.t


@dataclass
class _Run:
    pipeline: Pipeline
    events: list[DetectedContact] = field(default_factory=list)
    max_tau_nm: float = 0.0


def _run(w: np.ndarray, vehicle: VehicleConfig, cfg: MissionConfig) -> _Run:
    clock = _Clock()
    flight = _Flight([GyroSample(i * DT, *map(float, row)) for i, row in enumerate(w)], clock)
    p = Pipeline(flight, None, clock, vehicle, cfg)  # type: ignore[arg-type]
    p.detector.arm(0.0)
    out = _Run(p)

    def tap(_: object) -> None:
        while not p.events.empty():
            out.events.append(p.events.get_nowait())
        out.max_tau_nm = max(out.max_tau_nm, abs(p.tau_nm[0]))

    p.taps.append(tap)
    asyncio.run(p.run_gyro())
    tap(None)
    return out


def _spiky(n: int, seed: int = 0) -> tuple[np.ndarray, int]:
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, 0.033, (n, 3))
    spiked = np.flatnonzero(rng.random(n) < 5.0 * DT)
    for i in spiked:
        w[i, rng.integers(3)] += 10.0 if rng.random() < 0.5 else -10.0
    return w, len(spiked)


def _off(cfg: MissionConfig) -> MissionConfig:
    return cfg.model_copy(update={"gyro_filter": cfg.gyro_filter.model_copy(update={"max_step_rad_s": 0.0})})


def test_strong_spikes_make_events_without_the_filter_and_none_with_it(
    vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    w, n_spikes = _spiky(int(30 / DT))
    raw = _run(w, vehicle, _off(mission))
    assert raw.events and raw.max_tau_nm > 2.0  # each spike is a torque pulse of I * 10 rad/s / dt
    filtered = _run(w, vehicle, mission)
    assert filtered.events == [] and filtered.max_tau_nm < mission.detector.threshold_nm
    c = filtered.pipeline.counters()
    assert c["gyro_dropped"] == n_spikes and c["gyro_samples"] == len(w) and c["gyro_rereferenced"] == 0
    assert raw.pipeline.counters()["gyro_dropped"] == 0


def _torque(ext_nm: np.ndarray, vehicle: VehicleConfig, seed: int = 1) -> np.ndarray:
    """Roll rates whose momentum change is an external roll torque (the observer's model, arms still)."""
    ixx = vehicle.inertia_kg_m2[0][0]
    w = np.random.default_rng(seed).normal(0.0, 0.005, (len(ext_nm), 3))
    w[:, 0] += np.cumsum(ext_nm) * DT / ixx
    return w


@pytest.mark.parametrize(
    ("profile", "confirmed"),
    [
        ("press", True),  # a touch the arm keeps pressing on: the torque stays (and grows)
        ("impulse", False),  # faults.yaml false-contact-active: -1 N m for 0.15 s in free air
    ],
)
def test_the_pipeline_confirms_a_persisting_torque_and_rejects_an_impulse(
    profile: str, confirmed: bool, vehicle: VehicleConfig, mission: MissionConfig
) -> None:
    t = np.arange(int(2.5 / DT)) * DT
    if profile == "press":
        ext = np.clip(0.5 + (t - 1.0) * 1.0, 0.0, 0.9) * (t >= 1.0)
    else:
        ext = np.where((t >= 1.0) & (t < 1.15), -1.0, 0.0)
    run = _run(_torque(ext, vehicle), vehicle, mission)
    assert len(run.events) == 1
    ev = run.events[0].event
    assert run.pipeline.verdict(ev) is confirmed
    decided = run.pipeline.confirmer.decided_t_s
    assert decided == pytest.approx(ev.t_s + mission.probing.confirm_s, abs=1.01 * DT)


def test_rearming_cancels_a_pending_verdict(vehicle: VehicleConfig, mission: MissionConfig) -> None:
    t = np.arange(int(1.1 / DT)) * DT
    run = _run(_torque(np.where(t >= 1.0, 0.8, 0.0), vehicle), vehicle, mission)
    ev = run.events[0].event
    assert run.pipeline.verdict(ev) is None  # still pressing, the window not over
    run.pipeline.arm_detector()
    assert run.pipeline.verdict(ev) is False and not run.pipeline.confirmer.pending


def test_confirm_window_must_fit_in_the_refractory_time(mission: MissionConfig) -> None:
    from pydantic import ValidationError

    data = mission.model_dump()
    data["probing"]["confirm_s"] = 1.5
    with pytest.raises(ValidationError, match="refractory"):
        MissionConfig.model_validate(data)
    for bad in (-0.1, 2.5):
        data["probing"]["confirm_s"] = bad
        with pytest.raises(ValidationError):
            MissionConfig.model_validate(data)
    data["probing"]["confirm_s"] = 0.4
    data["probing"]["confirm_fraction"] = 0.0
    with pytest.raises(ValidationError):
        MissionConfig.model_validate(data)
