"""Rotor model: normalized command -> first-order motor lag -> thrust -> body wrench about the base CoM.

Geometry comes from uamflight.model.rotors (the app and the simulator share it), evaluated for the
*simulated* vehicle: thrust scale, motor time constant and CoM offset from the scenario's mismatch.
Scalar Python per step (four rotors); the wrench matrix is precomputed as tuples.
"""

from __future__ import annotations

import math

import numpy as np

from uamflight.config.vehicle import VehicleConfig
from uamflight.model.rotors import allocation_matrix


class RotorModel:
    """State: the lagged command of each motor (rotor speed for `quadratic`, thrust for `linear`)."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        dt_s: float,
        com_body_m: tuple[float, float, float],
        thrust_scale: float = 1.0,
        time_constant_s: float | None = None,
    ) -> None:
        tm = vehicle.thrust
        tau = tm.motor_time_constant_s if time_constant_s is None else time_constant_s
        # Exact discretization of the first-order lag; tau = 0 means the motor follows at once.
        self.alpha = 1.0 - math.exp(-dt_s / tau) if tau > 0.0 else 1.0
        self.quadratic = tm.kind == "quadratic"
        if self.quadratic:
            self.k = thrust_scale * tm.kf_n_s2_rad2 * tm.max_rotor_speed_rad_s**2
        else:
            self.k = thrust_scale * tm.thrust_per_command_n
        N = allocation_matrix(vehicle, com_body_m=np.asarray(com_body_m, dtype=float))
        # Per rotor: (fx, fy, fz, mx, my, mz) per newton of thrust, about the simulated base CoM.
        self.cols: tuple[tuple[float, ...], ...] = tuple(
            tuple(float(N[r, i]) for r in range(6)) for i in range(N.shape[1])
        )
        self.n = len(self.cols)
        self.state = [0.0] * self.n
        self.thrust_n = [0.0] * self.n

    def reset(self) -> None:
        self.state = [0.0] * self.n
        self.thrust_n = [0.0] * self.n

    def step(self, u: list[float]) -> tuple[float, float, float, float, float, float]:
        """Advance the lag one update toward commands u (clipped to 0..1); return the body wrench."""
        a, k, quad, st = self.alpha, self.k, self.quadratic, self.state
        fx = fy = fz = mx = my = mz = 0.0
        f = []
        for i, c in enumerate(self.cols):  # one pass per rotor (the rate loop's hot path)
            ui = u[i]
            ui = 0.0 if ui < 0.0 else (1.0 if ui > 1.0 else ui)
            s = st[i] + a * (ui - st[i])
            st[i] = s
            fi = k * s * s if quad else k * s
            f.append(fi)
            fx += c[0] * fi
            fy += c[1] * fi
            fz += c[2] * fi
            mx += c[3] * fi
            my += c[4] * fi
            mz += c[5] * fi
        self.thrust_n = f
        return (fx, fy, fz, mx, my, mz)
