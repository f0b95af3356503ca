"""Fault injection in the SITL world: the `faults:` section of a scenario, applied step by step.

`SimCore` builds a `FaultInjector` only when the scenario has a fault (the default path runs no fault
code at all). Per physics step it applies wind gusts (a world-frame force on the body's CoM), a false
contact (a body torque impulse, at a fixed time or after the first true roof contact) and a dead servo
(limp from its time on). `Lockstep` passes every published gyro sample through `gyro()` (spikes, a bias
step). The roof faults change only the world's copy of the scenario (`world_scenario`): the mission still
probes where the configured roof is. The battery and servo-bus faults are read by the app-side backend
(uamflight.backends.sim) through `battery()` and `BusFaults`, which emulate what PX4 and the Feetech bus
report. All randomness comes from its own generator seeded from the scenario seed, so a fault never
changes the noise draws of the rest of the world.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pybullet as p

from sim import pbframes as pf
from sim.scenario import BatteryFaults, FaultsConfig, Scenario, ServoBusFaults

if TYPE_CHECKING:
    from sim.core import SimCore

_FAULT_SEED_SALT = 0x5FA17  # the fault generator's stream, independent of the noise generator's


def world_scenario(sc: Scenario) -> Scenario:
    """The scenario the world is built from: the roof moved or removed by the roof faults."""
    rf = sc.faults.roof
    if not rf.missing and not any(rf.offset_ned_m):
        return sc
    cx, cy, cz = sc.roof.center_ned_m
    dx, dy, dz = rf.offset_ned_m
    roof = sc.roof.model_copy(
        update={"present": sc.roof.present and not rf.missing, "center_ned_m": (cx + dx, cy + dy, cz + dz)}
    )
    return sc.model_copy(update={"roof": roof})


def battery(cfg: BatteryFaults, t_s: float) -> tuple[float, float]:
    """(voltage [V], remaining [0..1]) at sim time t_s."""
    if cfg.drain_start_s is None or t_s <= cfg.drain_start_s:
        return cfg.full_v, 1.0
    remaining = max(0.0, 1.0 - cfg.drain_per_s * (t_s - cfg.drain_start_s))
    return cfg.empty_v + (cfg.full_v - cfg.empty_v) * remaining, remaining


class BusFaults:
    """One bus cycle's fate as FeetechArms would see it: each attempt may time out or come back corrupt;
    `retries` retries; a cycle whose every attempt failed raises ServoTimeout / ServoChecksumError for one
    servo, which FeetechArms latches as lost."""

    def __init__(self, cfg: ServoBusFaults, servo_ids: tuple[int, ...], seed: int) -> None:
        self.cfg = cfg
        self.ids = servo_ids
        self.rng = np.random.default_rng([seed, _FAULT_SEED_SALT, 1])
        self.timeouts = 0
        self.checksum_errors = 0
        self.retries = 0

    def cycle(self, t_s: float) -> tuple[str, int] | None:
        """None: the cycle succeeded (maybe after retries); else ("timeout" | "checksum", servo id)."""
        c = self.cfg
        if c.dead_servo_id is not None and t_s >= c.dead_at_s and c.dead_servo_id in self.ids:
            self.timeouts += 1
            return ("timeout", c.dead_servo_id)
        if c.timeout_rate <= 0.0 and c.corrupt_rate <= 0.0:
            return None
        failure: tuple[str, int] | None = None
        for attempt in range(c.retries + 1):
            u = float(self.rng.random())
            if u < c.timeout_rate:
                self.timeouts += 1
                failure = ("timeout", self.ids[int(self.rng.integers(len(self.ids)))])
            elif u < c.timeout_rate + c.corrupt_rate:
                self.checksum_errors += 1
                failure = ("checksum", self.ids[int(self.rng.integers(len(self.ids)))])
            else:
                return None
            if attempt < c.retries:
                self.retries += 1
        return failure


class FaultInjector:
    """The world-side faults of one run, applied from SimCore.step and Lockstep's gyro publishing."""

    def __init__(self, core: SimCore, faults: FaultsConfig, seed: int) -> None:
        self.core = core
        self.cfg = faults
        self.rng = np.random.default_rng([seed, _FAULT_SEED_SALT, 0])
        g = faults.gyro
        rate = g.spike_rate_hz / core.scenario.gyro_rate_hz if g.spike_rad_s > 0.0 else 0.0
        self._spike_p = min(1.0, rate)  # per published sample
        self._bias = (0.0, 0.0, 0.0)
        self.spikes = 0
        self.false_contact_s: float | None = None  # when the false contact started (truth, for the report)
        self._dead_joint = self._joint_of(faults.servo_bus.dead_servo_id)
        self._dead_applied = False
        self._torque_on = False

    def _joint_of(self, servo_id: int | None) -> int | None:
        if servo_id is None:
            return None
        v = self.core.vehicle
        ids = [s.id for side in ("right", "left") for s in v.arms[side].servos]
        return ids.index(servo_id) if servo_id in ids else None

    # --- per published gyro sample ------------------------------------------------------------------
    def gyro(self, t_s: float, x: float, y: float, z: float) -> tuple[float, float, float]:
        g = self.cfg.gyro
        if g.bias_jump_at_s is not None and t_s >= g.bias_jump_at_s:
            bx, by, bz = g.bias_jump_rad_s
            x, y, z = x + bx, y + by, z + bz
        if self._spike_p > 0.0 and float(self.rng.random()) < self._spike_p:
            self.spikes += 1
            axis = int(self.rng.integers(3))
            s = g.spike_rad_s if self.rng.random() < 0.5 else -g.spike_rad_s
            x, y, z = (x + s, y, z) if axis == 0 else (x, y + s, z) if axis == 1 else (x, y, z + s)
        return x, y, z

    # --- per physics step -------------------------------------------------------------------------------
    def step(self, t_s: float) -> None:
        core = self.core
        for gust in self.cfg.gusts:
            if gust.at_s <= t_s < gust.at_s + gust.duration_s:
                pos, _ = p.getBasePositionAndOrientation(core.world.body, physicsClientId=core.world.cid)
                p.applyExternalForce(
                    core.world.body, -1, pf.ned_to_pb(gust.force_ned_n), pos, p.WORLD_FRAME,
                    physicsClientId=core.world.cid,
                )  # fmt: skip
        fc = self.cfg.false_contact
        if fc is not None:
            start = fc.at_s
            if start is None and core.first_contact_s:
                start = min(core.first_contact_s.values()) + (fc.after_first_contact_s or 0.0)
            on = start is not None and start <= t_s < start + fc.duration_s
            if on != self._torque_on:
                self._torque_on = on
                if on:
                    self.false_contact_s = t_s
                core.external_torque_body_nm = fc.torque_body_nm if on else (0.0, 0.0, 0.0)
                core._update_wrench()
        j = self._dead_joint
        if j is not None and not self._dead_applied and t_s >= self.cfg.servo_bus.dead_at_s:
            # A dead servo: no torque, only its gear train's backdrive friction (torque-off model).
            self._dead_applied = True
            core.servos.enabled[j] = False
            core.servos._dirty[j] = True


def injector_for(core: SimCore, seed: int) -> FaultInjector | None:
    """The run's injector, or None when the scenario has no world-side fault (the default path)."""
    f = core.scenario.faults
    world_side = f.gyro != type(f.gyro)() or f.gusts or f.false_contact is not None
    if not world_side and f.servo_bus.dead_servo_id is None:
        return None
    return FaultInjector(core, f, seed)


__all__ = ["BusFaults", "FaultInjector", "battery", "injector_for", "world_scenario"]
