"""Outlying contacts (model.robust_plane) and the roughness prior of the plane's interval."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.errors import DegenerateGeometryError
from uamflight.model.frames import euler_to_matrix
from uamflight.model.plane_uncertainty import ContactGeometry, Sources, plane_interval
from uamflight.model.robust_plane import reject_outliers

INCLINE = math.radians(20.0)


def _roof(x: float, y: float) -> tuple[float, float, float]:
    """A 20 deg roof, downhill along +y (NED: z grows downhill)."""
    return (x, y, -1.0 + y * math.tan(INCLINE))


GRID = [_roof(x, y) for x in (-0.25, 0.0, 0.25) for y in (-0.4, 0.4)]


def _lifted(
    points: list[tuple[float, float, float]], i: int, dz_m: float
) -> list[tuple[float, float, float]]:
    out = list(points)
    p = out[i]
    out[i] = (p[0], p[1], p[2] + dz_m)
    return out


def test_a_contact_far_off_the_others_plane_is_left_out_and_named() -> None:
    rng = np.random.default_rng(1)
    noisy = [(p[0], p[1], p[2] + float(rng.normal(0.0, 0.002))) for p in GRID]
    pts = _lifted(noisy, 3, -0.06)  # 6 cm above the roof (NED up is -z)
    kept, out = reject_outliers(pts, [0.004] * len(pts), k=4.0)
    assert [o.index for o in out] == [3]
    assert kept == [0, 1, 2, 4, 5]
    assert out[0].distance_m > 0.04  # above the others' plane, by about the lift
    assert out[0].score > 4.0


def test_scatter_within_its_sigma_is_kept() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        pts = [(p[0], p[1], p[2] + float(rng.normal(0.0, 0.004))) for p in GRID]
        kept, out = reject_outliers(pts, [0.004] * len(pts), k=4.0)
        assert out == [] and kept == list(range(6))


def test_four_points_are_not_tested_whatever_their_scatter() -> None:
    pts = _lifted(GRID[:4], 1, -0.2)
    kept, out = reject_outliers(pts, [0.001] * 4, k=4.0)
    assert kept == [0, 1, 2, 3] and out == []


def test_the_threshold_decides() -> None:
    pts = _lifted(GRID, 0, 0.02)
    _, strict = reject_outliers(pts, [0.004] * 6, k=2.0)
    _, lax = reject_outliers(pts, [0.004] * 6, k=20.0)
    assert [o.index for o in strict] == [0] and lax == []


def test_two_outliers_of_seven_are_both_found() -> None:
    pts = [*GRID, _roof(0.1, 0.0)]
    pts = _lifted(_lifted(pts, 1, 0.08), 4, -0.07)
    kept, out = reject_outliers(pts, [0.003] * 7, k=4.0)
    assert sorted(o.index for o in out) == [1, 4]
    assert len(kept) == 5


def test_bad_input_is_a_model_error() -> None:
    with pytest.raises(DegenerateGeometryError):
        reject_outliers(GRID, [0.01] * 5, k=4.0)


def _geometry(points: list[tuple[float, float, float]]) -> list[ContactGeometry]:
    # Joint errors out of the way: the position and roughness sources only.
    J = np.zeros((3, 3))
    R = euler_to_matrix(0.0, 0.0, 0.0)
    return [ContactGeometry("right" if p[1] > 0 else "left", p, (0.0, p[1], 0.5), J, R) for p in points]


def _ci(points: list[tuple[float, float, float]], src: Sources) -> float:
    return plane_interval(_geometry(points), (1.0, 0.0, 0.0), np.eye(3), src).incline_ci95_deg


def test_the_roughness_prior_widens_a_three_point_interval() -> None:
    three = [GRID[0], GRID[1], GRID[5]]
    smooth = _ci(three, Sources(position_m=0.001))
    rough = _ci(three, Sources(position_m=0.001, roughness_m=0.01))
    assert rough > 3.0 * smooth


def _std(points: list[tuple[float, float, float]], src: Sources) -> float:
    return plane_interval(_geometry(points), (1.0, 0.0, 0.0), np.eye(3), src).incline_std_deg


def test_residuals_update_the_roughness_prior() -> None:
    src = Sources(position_m=0.001, roughness_m=0.01, roughness_dof=2.0)
    flat = _std(GRID, src)
    prior_only = _std(GRID, Sources(position_m=0.001, roughness_m=0.01, roughness_dof=1e9))
    rng = np.random.default_rng(3)
    rough_pts = [(p[0], p[1], p[2] + float(rng.choice([-0.02, 0.02]))) for p in GRID]
    rough = _std(rough_pts, src)
    # Six points on the plane: the residuals (zero) pull the prior down; scattered ones push it up.
    assert flat < 0.8 * prior_only
    assert rough > prior_only


def test_the_only_contact_off_a_line_is_never_left_out() -> None:
    """Five contacts of one arm along the body x axis and one of the other arm: without the lone one the
    rest is consistent but defines no plane (they are on a line, a few mm apart)."""
    rng = np.random.default_rng(4)
    line = [_roof(x, 0.15 + float(rng.normal(0.0, 0.005))) for x in (-0.5, -0.25, 0.0, 0.25, 0.5)]
    lone = _roof(0.0, -0.45)
    pts = [*line, (lone[0], lone[1], lone[2] - 0.03)]
    kept, out = reject_outliers(pts, [0.004] * 6, k=4.0)
    assert 5 in kept and all(o.index != 5 for o in out)
