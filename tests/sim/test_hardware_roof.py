"""Roof profiles: the pure geometry (plant.roof_profile) and the surface PyBullet builds from it."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from pydantic import ValidationError

from uamflight.config import load_vehicle
from uamflight_sim.physics import frames as pf
from uamflight_sim.physics.world import World
from uamflight_sim.plant.poses import roof_frame_ned
from uamflight_sim.plant.roof_profile import TYPICAL, grid, height_m, resolved
from uamflight_sim.scenario import RoofConfig, Scenario
from uamflight_sim.scenario.hardware import RoofProfile

KINDS = ("corrugated", "trapezoidal", "shingle")


@pytest.mark.parametrize("kind", KINDS)
def test_profiles_have_zero_mean_the_depth_and_the_period(kind: str) -> None:
    p = RoofProfile(kind=kind)  # type: ignore[arg-type]
    amp, lam = resolved(p)
    assert (amp, lam) == TYPICAL[kind]
    s = np.linspace(0.0, 10 * lam, 20001)[:-1]
    along = kind == "shingle"
    h = np.array([height_m(p, x, 0.3) if along else height_m(p, 0.3, x) for x in s])
    assert abs(h.mean()) < 1e-3 * amp
    assert h.max() - h.min() == pytest.approx(amp, rel=1e-3)
    assert h.max() == pytest.approx(-h.min(), rel=1e-3)  # symmetric: the heightfield needs no shift
    assert height_m(p, 0.123, 0.456) == pytest.approx(
        height_m(p, 0.123 + (lam if along else 0.0), 0.456 + (0.0 if along else lam))
    )
    # Constant along the other axis (ridges run downhill; shingle courses run across).
    other = [height_m(p, 0.3, x) if along else height_m(p, x, 0.3) for x in (0.0, 0.17, 0.9)]
    assert max(other) == pytest.approx(min(other))


def test_flat_is_flat_and_given_numbers_win() -> None:
    assert height_m(RoofProfile(), 0.1, 0.2) == 0.0
    p = RoofProfile(kind="corrugated", amplitude_m=0.006, wavelength_m=0.032)
    assert resolved(p) == (0.006, 0.032)
    with pytest.raises(ValidationError):
        RoofProfile(kind="tile")  # type: ignore[arg-type]
    with pytest.raises(ValidationError):
        RoofProfile(kind="corrugated", amplitude_m=0.5)


def test_grid_resolves_the_wave() -> None:
    n_a, n_b, d_a, d_b, data = grid(RoofProfile(kind="corrugated"), (2.0, 2.0))
    assert n_a % 2 == 1 and n_b % 2 == 1 and len(data) == n_a * n_b
    assert d_b <= 0.076 / 16 + 1e-12 and d_a == pytest.approx(0.1)
    assert (n_b - 1) * d_b == pytest.approx(2.0)


@pytest.mark.sitl
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("incline", [0.0, 20.6])
def test_pybullet_surface_is_the_profile_about_the_mean_plane(kind: str, incline: float) -> None:
    roof = RoofConfig(incline_deg=incline, heading_deg=90.0, profile=RoofProfile(kind=kind))  # type: ignore[arg-type]
    world = World(load_vehicle(), Scenario(roof=roof, start={"position_ned_m": (-3.0, -3.0)}))  # type: ignore[arg-type]
    try:
        a, b, n = roof_frame_ned(roof)
        c = np.asarray(roof.center_ned_m)
        amp, lam = resolved(roof.profile)
        d_a = grid(roof.profile, roof.size_m)[2]
        rng = np.random.default_rng(1)
        for s_a, s_b in rng.uniform(-0.8, 0.8, size=(25, 2)):
            if kind == "shingle" and min((s_a / lam) % 1.0, 1.0 - (s_a / lam) % 1.0) * lam < 1.5 * d_a:
                continue  # the butt edge's step is spread over one grid cell
            on_plane = c + s_a * a + s_b * b
            frm, to = on_plane + 0.2 * n, on_plane - 0.2 * n  # along the normal (n is up)
            hit = pb.rayTest(pf.ned_to_pb(tuple(frm)), pf.ned_to_pb(tuple(to)), physicsClientId=world.cid)[0]
            assert hit[0] == world.roof_id
            h = float(np.dot(np.asarray(pf.pb_to_ned(hit[3])) - c, n))
            # Within the heightfield's linear interpolation between samples (16 per wave).
            assert h == pytest.approx(height_m(roof.profile, s_a, s_b), abs=0.03 * amp + 2e-4)
        # The ground truth is the mean plane, unchanged.
        assert world.roof_plane.incline_deg == incline
        assert np.allclose(world.roof_plane.normal_ned, n)
    finally:
        world.close()
