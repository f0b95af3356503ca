"""Plane from 2 points + axis, 3 points, N points: exactness, agreement, degenerate inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uamflight.errors import DegenerateGeometryError
from uamflight.model.surface import fit_plane, plane_from_three_points, plane_from_two_points_and_axis


def _basis(incline_deg: float, heading_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up-normal of a roof descending toward `heading_deg`, and two in-plane unit vectors."""
    a, h = math.radians(incline_deg), math.radians(heading_deg)
    n = np.array([math.sin(a) * math.cos(h), math.sin(a) * math.sin(h), -math.cos(a)])
    across = np.array([-math.sin(h), math.cos(h), 0.0])  # level line of the roof
    down = np.cross(across, n)
    return n, across, down / np.linalg.norm(down)


def _angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


planes = st.tuples(st.floats(0.5, 80.0), st.floats(0.0, 359.999), st.integers(0, 2**31 - 1))


@settings(max_examples=60, deadline=None)
@given(planes)
def test_noiseless_points_give_the_exact_plane(p: tuple[float, float, int]) -> None:
    incline, heading, seed = p
    n, e1, e2 = _basis(incline, heading)
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-2.0, 2.0, 3)
    coef = rng.uniform(-0.5, 0.5, (6, 2))
    pts = origin + coef[:, :1] * e1 + coef[:, 1:] * e2
    fits = [fit_plane(pts), plane_from_three_points(pts[0], pts[1], pts[2])]
    # Heading-aligned case: the body x axis lies in the roof (any in-plane axis not along the points' line).
    fits.append(plane_from_two_points_and_axis(pts[0], pts[1], e1 + 0.3 * e2))
    for pl in fits:
        assert pl.incline_deg == pytest.approx(incline, abs=1e-9)
        # The heading is the direction of the normal's horizontal part, of length sin(incline): its
        # round-off grows as 1/sin(incline) (undefined on a level roof), the incline's does not.
        assert _angle_diff_deg(pl.downhill_heading_deg, heading) < 1e-9 / math.sin(math.radians(incline))
        assert 0.0 <= pl.downhill_heading_deg < 360.0
        np.testing.assert_allclose(pl.normal, n, atol=1e-12)
        assert pl.normal[2] < 0.0
    assert fits[0].residual_rms_m < 1e-12 and fits[0].n_points == 6
    np.testing.assert_allclose(fits[0].centroid_ned_m, pts.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(fits[1].centroid, pts[:3].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(fits[2].centroid, pts[:2].mean(axis=0), atol=1e-12)


def test_two_and_three_points_agree_with_the_fit_on_coplanar_points() -> None:
    # The paper's flight geometry: two contacts side by side, body x along the roof's level line.
    _, across, down = _basis(20.6, 90.0)
    p1, p2, p3 = 0.45 * down, -0.45 * down, 0.3 * across
    two = plane_from_two_points_and_axis(p1, p2, across)
    three = plane_from_three_points(p1, p2, p3)
    full = fit_plane([p1, p2, p3, p1 + 0.5 * across])
    for pl in (two, three):
        np.testing.assert_allclose(pl.normal, full.normal, atol=1e-12)
        assert pl.incline_deg == pytest.approx(full.incline_deg, abs=1e-9)
        assert pl.downhill_heading_deg == pytest.approx(full.downhill_heading_deg, abs=1e-9)
    assert full.downhill_heading_deg == pytest.approx(90.0, abs=1e-9)


def test_residual_is_the_rms_distance() -> None:
    pts = np.array([[0, 0, 0.01], [1, 0, -0.01], [0, 1, -0.01], [1, 1, 0.01]], dtype=float)
    pl = fit_plane(pts)
    assert pl.residual_rms_m == pytest.approx(0.01, rel=1e-12)
    assert pl.incline_deg == pytest.approx(0.0, abs=1e-9)


def test_level_plane_has_heading_zero() -> None:
    pl = fit_plane([(0, 0, -1.0), (1, 0, -1.0), (0, 1, -1.0)])
    assert pl.incline_deg == 0.0 and pl.downhill_heading_deg == 0.0
    assert pl.normal == (0.0, 0.0, -1.0) or np.allclose(pl.normal, (0.0, 0.0, -1.0))


def test_normal_points_up_whatever_the_point_order() -> None:
    a, b, c = (0, 0, 0), (1, 0, -0.2), (0, 1, 0)
    assert plane_from_three_points(a, b, c).normal[2] < 0
    assert plane_from_three_points(a, c, b).normal[2] < 0
    assert plane_from_two_points_and_axis(a, b, (0, -1, 0)).normal[2] < 0
    assert plane_from_two_points_and_axis(b, a, (0, 1, 0)).normal[2] < 0


@pytest.mark.parametrize(
    "call",
    [
        lambda: plane_from_two_points_and_axis((1, 2, 3), (1, 2, 3), (1, 0, 0)),  # coincident
        lambda: plane_from_two_points_and_axis((0, 0, 0), (2, 0, 0), (1, 0, 0)),  # axis along the line
        lambda: plane_from_two_points_and_axis((0, 0, 0), (2, 0, 0), (-3, 0, 0)),
        lambda: plane_from_two_points_and_axis((0, 0, 0), (0, 1, 0), (0, 0, 0)),  # zero axis
        lambda: plane_from_two_points_and_axis((0, 0, math.nan), (0, 1, 0), (1, 0, 0)),
        lambda: plane_from_two_points_and_axis((0, 0, 0), (0, 1, 0), (math.inf, 0, 0)),
        lambda: plane_from_three_points((0, 0, 0), (0, 0, 0), (1, 0, 0)),  # coincident
        lambda: plane_from_three_points((0, 0, 0), (1, 1, 1), (2, 2, 2)),  # collinear
        lambda: plane_from_three_points((0, 0, 0), (1, 0, 0), (0, math.nan, 0)),
        lambda: fit_plane([(0, 0, 0), (1, 0, 0)]),  # too few
        lambda: fit_plane([(1, 1, 1)] * 5),  # coincident
        lambda: fit_plane([(t, 2 * t, -t) for t in range(6)]),  # collinear
        lambda: fit_plane([(0, 0, 0), (1, 0, 0), (0, 1, math.inf)]),
        lambda: fit_plane(np.zeros((4, 2))),  # wrong shape
    ],
)
def test_degenerate_inputs_raise(call) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(DegenerateGeometryError):
        call()
