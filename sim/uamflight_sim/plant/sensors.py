"""Sensor models: gyro (white noise, bias, bias random walk), mocap position, estimate noise, and the
random body torque that stands in for turbulence and propeller imbalance.

All randomness comes from one seeded numpy Generator. Each stream draws its normals in batches of
`BATCH` (a numpy call per batch, Python floats per sample: fast), and batches are drawn on demand in
the deterministic order of the lockstep run, so the same seed gives a bit-identical run.
"""

from __future__ import annotations

import math

import numpy as np

from uamflight_sim.scenario import NoiseConfig

BATCH = 4096


class NormalStream:
    """Standard normal samples as Python floats, refilled in batches from the shared generator."""

    __slots__ = ("_buf", "_i", "_rng")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(BATCH).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class VectorStream:
    """Rows of `width` standard normals (one list per call: cheaper than `width` scalar draws)."""

    __slots__ = ("_buf", "_i", "_rng", "_w")

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self._rng = rng
        self._w = width
        self._buf: list[list[float]] = []
        self._i = 0

    def next(self) -> list[float]:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal((BATCH // self._w, self._w)).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class Gyro:
    """Body-rate sensor: w_meas = w_true + bias + white noise; the bias walks (per sample)."""

    def __init__(
        self, noise: NoiseConfig, rate_hz: float, rng: np.random.Generator, bias: bool = True
    ) -> None:
        self.std = noise.gyro_noise_rad_s
        self.walk = noise.gyro_bias_walk_rad_s2 * math.sqrt(1.0 / rate_hz) if bias else 0.0
        self.n = VectorStream(rng, 6)
        s = noise.gyro_bias_rad_s if bias else 0.0
        b0 = self.n.next()
        self.bias = [s * b0[0], s * b0[1], s * b0[2]]

    def sample(self, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
        r = self.n.next()
        b = self.bias
        w = self.walk
        b[0] += w * r[3]
        b[1] += w * r[4]
        b[2] += w * r[5]
        sx, sy, sz = self.std
        return (wx + b[0] + sx * r[0], wy + b[1] + sy * r[1], wz + b[2] + sz * r[2])


class Estimate:
    """What the autopilot's estimator reports with mocap: truth plus small white noise."""

    def __init__(self, noise: NoiseConfig, rng: np.random.Generator) -> None:
        self.sp = noise.mocap_position_m
        self.sv = noise.velocity_m_s
        self.sa = noise.attitude_rad
        self.n = VectorStream(rng, 3)

    def position(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        r, s = self.n.next(), self.sp
        return (p[0] + s * r[0], p[1] + s * r[1], p[2] + s * r[2])

    def velocity(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        r, s = self.n.next(), self.sv
        return (v[0] + s * r[0], v[1] + s * r[1], v[2] + s * r[2])

    def attitude(self, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """q * (1, d/2): a small random rotation about body axes, renormalized."""
        if self.sa == 0.0:
            return q
        r, h = self.n.next(), 0.5 * self.sa
        dx, dy, dz = h * r[0], h * r[1], h * r[2]
        w, x, y, z = q
        qw = w - x * dx - y * dy - z * dz
        qx = x + w * dx + y * dz - z * dy
        qy = y + w * dy - x * dz + z * dx
        qz = z + w * dz + x * dy - y * dx
        m = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        return (qw / m, qx / m, qy / m, qz / m)


class Disturbance:
    """A random body torque: first-order (Ornstein-Uhlenbeck) noise per axis with the given std."""

    def __init__(self, noise: NoiseConfig, dt_s: float, rng: np.random.Generator) -> None:
        a = math.exp(-2.0 * math.pi * noise.disturbance_bandwidth_hz * dt_s)
        self.a = a
        self.b = tuple(s * math.sqrt(1.0 - a * a) for s in noise.disturbance_torque_nm)
        self.on = any(s > 0.0 for s in noise.disturbance_torque_nm)
        self.n = VectorStream(rng, 3)
        self.tau = [0.0, 0.0, 0.0]

    def step(self) -> tuple[float, float, float]:
        if not self.on:
            return (0.0, 0.0, 0.0)
        a, b, t = self.a, self.b, self.tau
        r = self.n.next()
        t[0] = a * t[0] + b[0] * r[0]
        t[1] = a * t[1] + b[1] * r[1]
        t[2] = a * t[2] + b[2] * r[2]
        return (t[0], t[1], t[2])
