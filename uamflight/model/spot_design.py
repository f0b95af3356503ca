"""Where the next contact tells most about the incline: the candidate spot that narrows it most.

Refining (mission.refine) adds contacts one at a time while the incline's interval is too wide. On a
profiled roof the interval is set by the independent scatter of the points along the normal (a contact on
a crest or in a valley), and a least-squares plane's slope error under independent scatter shrinks with
the points' spread along the slope: a spot far out along the fall line is worth more than one beside the
others. This ranks candidate spots by the incline variance of the plane through the points so far and
the candidate, for equal independent height noise per point (sigma^2 = 1): the plane z = a + g . (x, y),
cov(a, g) = (A^T A)^-1, var(incline) = u^T cov(g) u with u = d atan|g| / d g at the current gradient. The
shared sources (joint zeros, attitude) move all points alike and are not changed by where the next one is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Vec2f = tuple[float, float]
_LEVEL_GRADIENT = 1e-9  # |g| below this: a level estimate, whose incline spread is the widest direction's
_SINGULAR = math.inf  # the candidate and the points still do not define a plane


def incline_variance(points_xy_m: Sequence[Vec2f], gradient: Vec2f) -> float:
    """The incline variance [rad^2 per m^2 of height noise] of a plane fitted through these points."""
    A = np.array([[1.0, x, y] for x, y in points_xy_m], dtype=float)
    if A.shape[0] < 3:
        return _SINGULAR
    M = A.T @ A
    if np.linalg.cond(M) > 1e12:
        return _SINGULAR
    C = np.linalg.inv(M)[1:, 1:]
    gx, gy = gradient
    r = math.hypot(gx, gy)
    if r < _LEVEL_GRADIENT:
        return float(np.max(np.linalg.eigvalsh(C)))
    u = np.array([gx, gy]) / (r * (1.0 + r * r))
    return float(u @ C @ u)


def rank_spots(points_xy_m: Sequence[Vec2f], candidates_xy_m: Sequence[Vec2f], gradient: Vec2f) -> list[int]:
    """Candidate indices, the one that leaves the narrowest incline first (ties: the given order)."""
    base = list(points_xy_m)
    score = [incline_variance([*base, c], gradient) for c in candidates_xy_m]
    return sorted(range(len(candidates_xy_m)), key=lambda i: (score[i], i))
