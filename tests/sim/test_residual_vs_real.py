"""The simulated hover's observer residual against the real vehicle's (tests/data real hover log)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import pyulog  # a core dependency: missing is a failure (test_core_dependencies), not a skip

from uamflight.config import load_mission
from uamflight.model.observer import MomentumObserver, replay
from uamflight_sim.scenario import Scenario, load_scenario
from uamflight_sim.system import SimulatedSystem

pytestmark = pytest.mark.sitl
LOG = Path(__file__).resolve().parents[1] / "data" / "px4-real-hover-2025-08-26.ulg"
HOVER_S = (17.0, 44.0)  # steady hover in the real log (seed-system notes)


def real_residual_std(vehicle, gain: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    ulog = pyulog.ULog(str(LOG), ["sensor_combined", "actuator_motors"])
    sc = ulog.get_dataset("sensor_combined").data
    am = ulog.get_dataset("actuator_motors").data
    t0 = min(sc["timestamp"][0], am["timestamp"][0])
    t = (sc["timestamp"] - t0) * 1e-6
    w = np.column_stack([sc[f"gyro_rad[{i}]"] for i in range(3)])
    tm = (am["timestamp"] - t0) * 1e-6
    U = np.column_stack([am[f"control[{i}]"] for i in range(len(vehicle.rotors))])
    idx = np.clip(np.searchsorted(tm, t, side="right") - 1, 0, len(tm) - 1)  # command held at each sample
    cfg = load_mission().observer.model_copy(update={"gain_rad_s": gain})
    tau = replay(vehicle, cfg, t, w, np.nan_to_num(U[idx]))
    m = (t > HOVER_S[0]) & (t < HOVER_S[1])
    return np.asarray(tau[m].std(axis=0))


def hover_scenario(profile: str) -> Scenario:
    """No roof; `hardware`: with the typical-hardware error sources (sim/scenarios/hardware.yaml)."""
    sc = Scenario(roof={"present": False})  # type: ignore[arg-type]
    if profile == "hardware":
        sc = sc.model_copy(update={"hardware": load_scenario("hardware").hardware})
    return sc


def sim_residual_std(vehicle, gain: float, seconds: float = 20.0, profile: str = "ideal") -> np.ndarray:  # type: ignore[no-untyped-def]
    core = SimulatedSystem(vehicle, hover_scenario(profile), seed=3)
    cfg = load_mission().observer.model_copy(update={"gain_rad_s": gain})
    obs = MomentumObserver.from_config(vehicle, cfg)
    core.ap.arm(0.0)
    core.ap.takeoff(0.0, 1.1)
    out = []
    for _ in range(round((6.0 + seconds) / core.dt_s)):
        core.step()
        for t, u in core.out_motors:
            obs.set_motors(t, u)
        for t, q, qd, _ in core.out_arms:
            obs.set_arms(t, tuple(q[:3]), tuple(qd[:3]), tuple(q[3:]), tuple(qd[3:]))
        for t, x, y, z in core.out_gyro:
            tau = obs.update(t, x, y, z)
            if t > 6.0:
                out.append(tau)
        core.drain()
    core.close()
    return np.asarray(np.array(out).std(axis=0))


@pytest.mark.parametrize("profile", ["ideal", "hardware"])
@pytest.mark.parametrize("gain", [5.0, 10.0])
def test_simulated_hover_residual_is_like_the_real_one(vehicle, gain: float, profile: str) -> None:  # type: ignore[no-untyped-def]
    real = real_residual_std(vehicle, gain)
    simulated = sim_residual_std(vehicle, gain, profile=profile)
    print(f"K={gain:g} {profile}: real std {np.round(real, 4)} N m, simulated {np.round(simulated, 4)} N m")
    ratio = simulated / real
    assert np.all(ratio > 1 / 1.5) and np.all(ratio < 1.5), ratio
