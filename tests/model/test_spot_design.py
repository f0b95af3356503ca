"""The next refining spot: the one whose contact narrows the incline most (model.spot_design)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uamflight.model.spot_design import incline_variance, rank_spots

# Four contacts of a 3-D probe: two arms 0.65 m apart, one body-x step between them.
POINTS = [(0.0, 0.33), (0.0, -0.32), (0.25, 0.33), (0.25, -0.32)]
DOWNHILL_X = (math.tan(math.radians(20.0)), 0.0)  # a 20 deg roof falling along x


def _monte_carlo_incline_std(points: list[tuple[float, float]], g: tuple[float, float]) -> float:
    """The incline std of a least-squares plane through `points` under unit height noise, sampled."""
    rng = np.random.default_rng(3)
    A = np.array([[1.0, x, y] for x, y in points])
    z0 = A @ np.array([0.0, g[0], g[1]])
    sigma = 1e-3
    inc0 = math.atan(math.hypot(*g))
    out = []
    for _ in range(4000):
        coef, *_ = np.linalg.lstsq(A, z0 + sigma * rng.standard_normal(len(points)), rcond=None)
        out.append(math.atan(math.hypot(coef[1], coef[2])) - inc0)
    return float(np.std(out)) / sigma


def test_the_variance_is_that_of_the_least_squares_incline() -> None:
    pts = [*POINTS, (-0.25, 0.33)]
    predicted = math.sqrt(incline_variance(pts, DOWNHILL_X))
    assert predicted == pytest.approx(_monte_carlo_incline_std(pts, DOWNHILL_X), rel=0.05)


def test_a_spot_far_along_the_fall_line_comes_before_one_beside_the_others() -> None:
    candidates = [(0.125, 0.33), (0.5, 0.33), (-0.25, -0.32)]
    order = rank_spots(POINTS, candidates, DOWNHILL_X)
    assert order[0] in (1, 2) and order[-1] == 0


def test_on_a_roof_falling_across_the_body_the_lateral_spread_is_what_counts() -> None:
    across = (0.0, math.tan(math.radians(20.0)))
    # Steps along x do not spread the points along the fall line (y): a point off the others' y does.
    candidates = [(0.5, 0.33), (0.1, 0.0)]
    base = incline_variance(POINTS, across)
    gains = [base - incline_variance([*POINTS, c], across) for c in candidates]
    assert gains[0] > 0.0 and gains[1] < gains[0]  # the outer y, not the middle one
    assert rank_spots(POINTS, candidates, across) == [0, 1]


def test_points_that_do_not_define_a_plane_rank_last_and_ties_keep_their_order() -> None:
    line = [(0.0, 0.0), (0.1, 0.0)]
    assert incline_variance(line, DOWNHILL_X) == math.inf
    assert incline_variance([*line, (0.2, 0.0)], DOWNHILL_X) == math.inf
    assert rank_spots(line, [(0.3, 0.0), (0.0, 0.3), (0.0, 0.3)], DOWNHILL_X) == [1, 2, 0]


def test_a_level_estimate_ranks_by_its_widest_direction() -> None:
    v = incline_variance(POINTS, (0.0, 0.0))
    A = np.array([[1.0, x, y] for x, y in POINTS])
    C = np.linalg.inv(A.T @ A)[1:, 1:]
    assert v == pytest.approx(float(np.max(np.linalg.eigvalsh(C))))
