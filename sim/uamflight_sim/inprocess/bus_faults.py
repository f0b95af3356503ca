"""The faults the app-side sim backend (uamflight_sim.inprocess.backend) reads: the servo bus and the battery.

They emulate what the Feetech bus and PX4 report, so they never touch the world: `BusFaults` decides
one bus cycle's fate as FeetechArms would see it, `battery()` is the draining battery's voltage and
charge. Pure (numpy's generator only). Their randomness is the fault stream of uamflight_sim.plant.faults,
its own
sub-stream, so a bus fault changes no other draw of the run.
"""

from __future__ import annotations

import numpy as np

from uamflight_sim.plant.faults import FAULT_SEED_SALT
from uamflight_sim.scenario import BatteryFaults, ServoBusFaults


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
        self.rng = np.random.default_rng([seed, FAULT_SEED_SALT, 1])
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


__all__ = ["BusFaults", "battery"]
