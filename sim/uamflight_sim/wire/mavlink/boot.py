"""The simulated autopilot's boots: a reboot in flight, as PX4 does it (the companion fault campaign, #21).

A flight controller that reboots stops everything at once: no MAVLink either way, no motor outputs (its
ESCs see no signal: the vehicle falls), its controllers and offboard setpoint gone. It comes back
`down_s` later as a new boot: disarmed and landed (PX4's land detector starts landed), time_boot_ms and
time_usec counting from zero again, MAVLink sequence numbers from zero, every stream at its default
rate (SET_MESSAGE_INTERVAL is per boot), no failsafe latched. Parameters persist (PX4 keeps them in
flash). What the companion must get right is on its side: a sample clock that jumps back, streams at the
wrong rate, a vehicle that is no longer armed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Boots:
    """When the autopilot booted, on sim time [s]; its messages' times count from `boot_s`."""

    boot_s: float = 0.0
    down_until_s: float = math.nan  # rebooting until then (nan: running)
    reboots: list[tuple[float, float]] = field(default_factory=list)  # (went down, came back) [s, sim]

    def since(self, t_s: float) -> float:
        """The autopilot's boot time of sim time t_s (never negative: a sample from before the boot)."""
        return max(0.0, t_s - self.boot_s)

    @property
    def down(self) -> bool:
        return not math.isnan(self.down_until_s)
