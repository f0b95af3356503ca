"""Fault injection in the SITL world: the `faults:` section of a scenario, as effects per step.

Pure: the injector computes what the faults do, `SimulatedSystem` applies it. `SimulatedSystem` builds a
`FaultInjector` only when the scenario has a world-side fault (the default path runs no fault code at
all). Per physics step `step()` returns the `FaultEffects`: wind gusts (world-frame forces on the
body's CoM), a false contact (a body torque, at a fixed time or after the first true roof contact)
and a dead servo (limp from its time on). `SimulatedSystem.step` passes every published gyro sample through
`gyro()` (spikes, a bias step) and every bus cycle's currents through `currents()` (spikes on one servo,
a servo reading 0 A). The roof faults change only the world's copy of the scenario
(`world_scenario`): the mission still probes where the configured roof is. The battery and servo-bus
faults are read by the app-side backend (uamflight_sim.inprocess.bus_faults). All randomness comes from its
own generator
seeded from the scenario seed, so a fault never changes the noise draws of the rest of the world.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uamflight_sim.scenario import FaultsConfig, Scenario

Vec3 = tuple[float, float, float]
#: The fault generators' stream, independent of the noise generator's (sub-streams 0 world, 1 bus).
FAULT_SEED_SALT = 0x5FA17
_ZERO: Vec3 = (0.0, 0.0, 0.0)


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


@dataclass(frozen=True, slots=True)
class FaultEffects:
    """What the world-side faults do to the simulated system at one physics step."""

    #: Gust forces acting during this step, world NED [N], each applied at the body's CoM.
    gust_forces_ned_n: tuple[Vec3, ...] = ()
    #: The false contact's extra body torque [N m], (0, 0, 0) when none acts.
    torque_body_nm: Vec3 = _ZERO
    #: Joints (0..5: right q1..q3, left q1..q3) whose servo is dead: torque off from now on.
    limp_joints: tuple[int, ...] = ()


NO_EFFECTS = FaultEffects()


class FaultInjector:
    """The world-side faults of one run: `gyro()` per published gyro sample, `step()` per physics step."""

    def __init__(
        self, faults: FaultsConfig, servo_ids: tuple[int, ...], gyro_rate_hz: float, seed: int
    ) -> None:
        self.cfg = faults
        self.rng = np.random.default_rng([seed, FAULT_SEED_SALT, 0])
        g = faults.gyro
        rate = g.spike_rate_hz / gyro_rate_hz if g.spike_rad_s > 0.0 else 0.0
        self._spike_p = min(1.0, rate)  # per published sample
        self.spikes = 0
        self.false_contact_s: float | None = None  # when the false contact started (truth, for the report)
        dead = faults.servo_bus.dead_servo_id
        self._dead_joint = servo_ids.index(dead) if dead is not None and dead in servo_ids else None
        c = faults.current
        self._spike_joint = servo_ids.index(c.spike_servo_id) if c.spike_servo_id in servo_ids else None
        self._zero_joint = servo_ids.index(c.zero_servo_id) if c.zero_servo_id in servo_ids else None
        self._current_rng = np.random.default_rng([seed, FAULT_SEED_SALT, 2])
        self.current_spikes = 0
        self._torque_on = False
        self._key: tuple[object, ...] = ((), False, False)
        self._effects = NO_EFFECTS

    # --- per published gyro sample ------------------------------------------------------------------
    def gyro_silent(self, t_s: float) -> bool:
        """The companion's gyro stream has stopped (the autopilot's own IMU flies on)."""
        t = self.cfg.gyro.silent_from_s
        return t is not None and t_s >= t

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

    # --- per servo bus cycle ------------------------------------------------------------------------------
    def currents(self, t_s: float, cur: list[float], period_s: float) -> list[float]:
        """The six currents as read (right q1..q3, left q1..q3) [A]: spikes and a dead reading applied."""
        c = self.cfg.current
        j = self._spike_joint
        if j is not None and c.spike_a > 0.0 and self._current_rng.random() < c.spike_rate_hz * period_s:
            self.current_spikes += 1
            cur = list(cur)
            cur[j] += c.spike_a if self._current_rng.random() < 0.5 else -c.spike_a
        z = self._zero_joint
        if z is not None and t_s >= c.zero_at_s:
            cur = list(cur)
            cur[z] = 0.0
        return cur

    # --- per physics step -------------------------------------------------------------------------------
    def step(self, t_s: float, first_contact_s: Mapping[str, float]) -> FaultEffects:
        """The effects at the step starting at t_s (the same object while nothing changes)."""
        cfg = self.cfg
        gusts = tuple(g.force_ned_n for g in cfg.gusts if g.at_s <= t_s < g.at_s + g.duration_s)
        fc = cfg.false_contact
        if fc is not None:
            start = fc.at_s
            if start is None and first_contact_s:
                start = min(first_contact_s.values()) + (fc.after_first_contact_s or 0.0)
            on = start is not None and start <= t_s < start + fc.duration_s
            if on and not self._torque_on:
                self.false_contact_s = t_s
            self._torque_on = on
        dead = self._dead_joint is not None and t_s >= cfg.servo_bus.dead_at_s
        key = (gusts, self._torque_on, dead)
        if key != self._key:
            self._key = key
            self._effects = FaultEffects(
                gusts,
                fc.torque_body_nm if fc is not None and self._torque_on else _ZERO,
                (self._dead_joint,) if dead and self._dead_joint is not None else (),
            )
        return self._effects


def injector_for(scenario: Scenario, servo_ids: tuple[int, ...], seed: int) -> FaultInjector | None:
    """The run's injector, or None when the scenario has no world-side fault (the default path)."""
    f = scenario.faults
    world_side = (
        f.gyro != type(f.gyro)() or f.gusts or f.false_contact is not None or f.current != type(f.current)()
    )
    if not world_side and f.servo_bus.dead_servo_id is None:
        return None
    return FaultInjector(f, servo_ids, scenario.gyro_rate_hz, seed)


__all__ = ["FAULT_SEED_SALT", "NO_EFFECTS", "FaultEffects", "FaultInjector", "injector_for", "world_scenario"]
