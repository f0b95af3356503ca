"""Outlying contacts: the ones whose distance to the plane of the others is too large for their error sources.

Each point i of a set is scored against the plane fitted to the others (leave one out): its distance d_i
over the std that distance has if nothing is wrong. That std is the point's own (sigma_i: its independent
sources along the normal, `plane_uncertainty.normal_sigmas_m`) and the uncertainty of the others' plane
where point i lies (their mean sigma^2 times the leverage of i in their fit: far from their centroid the
plane extrapolates). A set is consistent when every score is at most k. Below 5 points an outlier cannot be
told from the point that would have to move to meet it (with 4, every point is off the others' plane by
the same amount in sigma), so nothing is tested. Removing the worst point and repeating is not enough: two
outliers on opposite corners tilt the plane so that good points score worst; `reject_outliers` searches the
sets instead.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uamflight.errors import DegenerateGeometryError
from uamflight.model.frames import FloatArray
from uamflight.model.surface import fit_plane

MIN_POINTS_TESTED = 5
# A kept set must span at least this share of the whole set's narrower in-plane extent: the points of one
# arm lie on a line along the body x axis, and leaving out the other arm's only contact would keep a
# consistent set that defines no plane (SITL: a 75 deg estimate of a 32 deg roof).
MIN_SPREAD_KEPT = 0.5


@dataclass(frozen=True)
class Outlier:
    index: int  # into the points given
    distance_m: float  # signed, along the others' plane's up normal (positive: above it)
    score: float  # |distance| over its std [-]


def _score(P: FloatArray, sigmas: Sequence[float], i: int) -> tuple[float, float]:
    """(signed distance [m], score) of point i against the plane of the others."""
    others = np.delete(P, i, axis=0)
    plane = fit_plane(others)
    n = np.asarray(plane.normal, dtype=float)
    c = others.mean(axis=0)
    d = float(n @ (P[i] - c))
    # Leverage of point i in the others' fit z = a + b u + c v (u, v in-plane coordinates).
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= float(np.linalg.norm(e1))
    e2 = np.cross(n, e1)
    A = np.column_stack([np.ones(len(others)), (others - c) @ e1, (others - c) @ e2])
    a = np.array([1.0, float((P[i] - c) @ e1), float((P[i] - c) @ e2)])
    h = float(a @ np.linalg.solve(A.T @ A, a))
    s_others = [s for j, s in enumerate(sigmas) if j != i]
    var = sigmas[i] ** 2 + h * float(np.mean(np.square(s_others)))
    return d, abs(d) / math.sqrt(var) if var > 0.0 else math.inf


def _minor_spread_m(P: FloatArray) -> float:
    """The RMS extent of the points across their longer in-plane axis (0: collinear)."""
    s = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return float(s[1]) / math.sqrt(len(P))


def _worst(P: FloatArray, sigmas: Sequence[float]) -> tuple[float, float]:
    """(the highest leave-one-out score, the sum of squared scores) of a set of points; inf if degenerate."""
    scores = []
    for i in range(len(P)):
        try:
            scores.append(_score(P, sigmas, i)[1])
        except (DegenerateGeometryError, np.linalg.LinAlgError):
            return math.inf, math.inf
    return max(scores), float(np.sum(np.square(scores)))


def reject_outliers(
    points: Sequence[Sequence[float]], sigmas_m: Sequence[float], k: float
) -> tuple[list[int], list[Outlier]]:
    """(indices kept, outliers left out, by index) of `points` against threshold k.

    The fewest contacts are left out that make the rest consistent (every kept point within k of the
    plane of the other kept points): all sets of 0, 1, ... removals are tried (N is small), up to
    (N - 3) // 2 and while 4 remain, so the kept points are always a clear majority, and never one that
    leaves the rest without their spread (MIN_SPREAD_KEPT). Of several
    consistent sets of the same size the tightest (sum of squared scores) wins. When no such set exists
    the scatter is the roof's, not one contact's: nothing is left out (the interval widens instead).
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(sigmas_m) != len(P):
        raise DegenerateGeometryError(f"{len(P)} points and {len(sigmas_m)} sigmas")
    n = len(P)
    every = list(range(n))
    if n < MIN_POINTS_TESTED:
        return every, []
    spread = _minor_spread_m(P)
    for r in range(0, min((n - 3) // 2, n - 4) + 1):
        best: tuple[float, tuple[int, ...]] | None = None
        for removed in itertools.combinations(every, r):
            kept = [j for j in every if j not in removed]
            if r and _minor_spread_m(P[kept]) < MIN_SPREAD_KEPT * spread:
                continue
            worst, total = _worst(P[kept], [sigmas_m[j] for j in kept])
            if worst <= k and (best is None or total < best[0]):
                best = (total, removed)
        if best is not None:
            kept = [j for j in every if j not in best[1]]
            out = []
            for j in best[1]:
                d, score = _score(P[[*kept, j]], [*(sigmas_m[m] for m in kept), sigmas_m[j]], len(kept))
                out.append(Outlier(j, d, score))
            return kept, out
    return every, []
