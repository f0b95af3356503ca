"""Roof surface profiles about the roof's mean plane (pure geometry, no PyBullet).

Roof frame: s_a downhill along the mean plane, s_b across it, height h along the upward normal; the
origin is the top-surface centre. Every profile has zero mean and a height range symmetric about zero,
so the configured plane (what the ground truth reports) is the profile's mean plane and PyBullet's
heightfield, which centres its height range on its origin, needs no shift.
- corrugated: a sine across the slope (the crests run downhill, as the sheets are laid);
- trapezoidal: flat crests and valleys of a quarter wavelength each, joined by straight flanks, across;
- shingle: a sawtooth down the slope, each course rising by the step towards its lower (butt) edge.
Typical numbers (docs/sim-fidelity.md): corrugated 17.5 mm / 76 mm, trapezoidal 35 mm / 200 mm,
shingle 10 mm / 135 mm.
"""

from __future__ import annotations

import math

from uamflight_sim.scenario.hardware import RoofProfile

#: kind -> (crest-to-valley depth, wavelength) [m] when the scenario does not give them.
TYPICAL: dict[str, tuple[float, float]] = {
    "flat": (0.0, 1.0),
    "corrugated": (0.0175, 0.076),
    "trapezoidal": (0.035, 0.2),
    "shingle": (0.010, 0.135),
}
#: Heightfield samples per wavelength along the axis the profile varies on.
SAMPLES_PER_WAVE = 16
MIN_SPACING_M = 0.003
FLAT_AXIS_SAMPLES = 21


def resolved(profile: RoofProfile) -> tuple[float, float]:
    """(amplitude, wavelength) [m], the kind's typical values where the scenario gives none."""
    a0, l0 = TYPICAL[profile.kind]
    a = a0 if profile.amplitude_m is None else profile.amplitude_m
    lam = l0 if profile.wavelength_m is None else profile.wavelength_m
    return a, lam


def _wave(kind: str, phase: float) -> float:
    """Unit wave (range -0.5..0.5, mean 0) at phase in [0, 1)."""
    if kind == "corrugated":
        return 0.5 * math.sin(2.0 * math.pi * phase)
    if kind == "trapezoidal":
        # crest 0..0.25, flank down 0.25..0.5, valley 0.5..0.75, flank up 0.75..1.
        if phase < 0.25:
            return 0.5
        if phase < 0.5:
            return 0.5 - 4.0 * (phase - 0.25)
        if phase < 0.75:
            return -0.5
        return -0.5 + 4.0 * (phase - 0.75)
    if kind == "shingle":
        return phase - 0.5
    return 0.0


def varies_along_slope(kind: str) -> bool:
    return kind == "shingle"


def height_m(profile: RoofProfile, s_a_m: float, s_b_m: float) -> float:
    """Surface height above the mean plane at (downhill, across) roof coordinates [m]."""
    amp, lam = resolved(profile)
    if profile.kind == "flat" or amp == 0.0:
        return 0.0
    s = s_a_m if varies_along_slope(profile.kind) else s_b_m
    return amp * _wave(profile.kind, (s / lam) % 1.0)


def _axis(size_m: float, lam_m: float, varies: bool) -> tuple[int, float]:
    """(odd sample count, spacing) for one axis of the grid, centred on the origin."""
    if not varies:
        n = FLAT_AXIS_SAMPLES
    else:
        n = max(3, math.ceil(size_m / max(MIN_SPACING_M, lam_m / SAMPLES_PER_WAVE)) + 1)
        n += 1 - n % 2
    return n, size_m / (n - 1)


def grid(profile: RoofProfile, size_m: tuple[float, float]) -> tuple[int, int, float, float, list[float]]:
    """Heightfield samples: (n_a, n_b, spacing_a, spacing_b, heights), heights[i_a + i_b * n_a]."""
    _, lam = resolved(profile)
    along = varies_along_slope(profile.kind)
    n_a, d_a = _axis(size_m[0], lam, along)
    n_b, d_b = _axis(size_m[1], lam, not along)
    c_a, c_b = (n_a - 1) / 2.0, (n_b - 1) / 2.0
    data = [height_m(profile, (i - c_a) * d_a, (j - c_b) * d_b) for j in range(n_b) for i in range(n_a)]
    return n_a, n_b, d_a, d_b, data
