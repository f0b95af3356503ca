"""The roof plane from contact points, world NED: normal (pointing up), incline and downhill heading.

The up-normal's horizontal part points downhill, so the downhill heading is atan2(n_y, n_x) (the seed's
yaw). A level plane has no downhill direction; its heading is defined as 0 deg (north).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uamflight.errors import DegenerateGeometryError
from uamflight.model.frames import FloatArray

Vec3f = tuple[float, float, float]
# Points closer than this, or spreads thinner than this, do not define a direction [m].
_MIN_LENGTH_M = 1e-6
# Below this sine of the angle between two directions they count as parallel.
_MIN_SINE = 1e-6
# Horizontal normal components below this count as a level plane (heading undefined -> 0).
_LEVEL_EPS = 1e-12


@dataclass(frozen=True)
class Plane:
    normal: Vec3f  # unit, pointing up (n_z < 0 in NED)
    centroid_ned_m: Vec3f
    incline_deg: float
    downhill_heading_deg: float  # from north, [0, 360)
    residual_rms_m: float
    n_points: int
    # 95 % half-widths [deg] (model.plane_uncertainty): the true value is expected within estimate +- this.
    # None: not computed, or (heading) assumed from the body x axis by a 2-point plane, or a level plane.
    incline_ci95_deg: float | None = None
    heading_ci95_deg: float | None = None
    # Indices (into the contacts the plane was estimated from) of the contacts left out as outliers.
    outliers: tuple[int, ...] = ()

    @property
    def centroid(self) -> Vec3f:
        return self.centroid_ned_m


def _as_points(points: FloatArray | Sequence[Sequence[float]], min_n: int) -> FloatArray:
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < min_n:
        raise DegenerateGeometryError(f"need at least {min_n} points of 3 coordinates, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise DegenerateGeometryError("points must be finite")
    return P


def _make(normal: FloatArray, centroid: FloatArray, residual_rms_m: float, n_points: int) -> Plane:
    n = normal / float(np.linalg.norm(normal))
    if n[2] > 0.0:
        n = -n
    nx, ny, nz = float(n[0]), float(n[1]), float(n[2])
    incline = math.degrees(math.atan2(math.hypot(nx, ny), -nz))
    heading = 0.0 if math.hypot(nx, ny) < _LEVEL_EPS else math.degrees(math.atan2(ny, nx)) % 360.0
    if heading >= 360.0:  # -tiny % 360 rounds to 360
        heading = 0.0
    c = (float(centroid[0]), float(centroid[1]), float(centroid[2]))
    return Plane((nx, ny, nz), c, incline, heading, residual_rms_m, n_points)


def plane_from_two_points_and_axis(
    p1: FloatArray | Vec3f, p2: FloatArray | Vec3f, axis_world: FloatArray | Vec3f
) -> Plane:
    """The paper's 2-contact case: the plane holds the line p1-p2 and the direction `axis_world`.

    In flight the axis is the body x axis in the world (the roof is assumed heading-aligned).
    """
    P = _as_points([tuple(p1), tuple(p2)], 2)
    a = np.asarray(axis_world, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise DegenerateGeometryError("axis must be three finite numbers")
    r = P[1] - P[0]
    lr, la = float(np.linalg.norm(r)), float(np.linalg.norm(a))
    if lr < _MIN_LENGTH_M:
        raise DegenerateGeometryError(f"the two points coincide ({lr:.2e} m apart)")
    if la < 1e-12:
        raise DegenerateGeometryError("axis is zero")
    n = np.cross(r, a)
    if float(np.linalg.norm(n)) < _MIN_SINE * lr * la:
        raise DegenerateGeometryError("axis is parallel to the line through the points")
    return _make(n, P.mean(axis=0), 0.0, 2)


def plane_from_three_points(p1: FloatArray | Vec3f, p2: FloatArray | Vec3f, p3: FloatArray | Vec3f) -> Plane:
    """n = (p1 - p2) x (p1 - p3), centroid the mean of the three (paper)."""
    P = _as_points([tuple(p1), tuple(p2), tuple(p3)], 3)
    r1, r2 = P[0] - P[1], P[0] - P[2]
    l1, l2 = float(np.linalg.norm(r1)), float(np.linalg.norm(r2))
    if min(l1, l2, float(np.linalg.norm(P[1] - P[2]))) < _MIN_LENGTH_M:
        raise DegenerateGeometryError("two of the three points coincide")
    n = np.cross(r1, r2)
    if float(np.linalg.norm(n)) < _MIN_SINE * l1 * l2:
        raise DegenerateGeometryError("the three points are collinear")
    return _make(n, P.mean(axis=0), 0.0, 3)


def fit_plane(points: FloatArray | list[Vec3f] | tuple[Vec3f, ...]) -> Plane:
    """Least-squares plane through N >= 3 points: SVD of the centred points; RMS distance as residual."""
    P = _as_points(points, 3)
    centroid = P.mean(axis=0)
    X = P - centroid
    _, s, Vt = np.linalg.svd(X, full_matrices=False)
    n_pts = P.shape[0]
    if s[0] / math.sqrt(n_pts) < _MIN_LENGTH_M:
        raise DegenerateGeometryError("the points coincide")
    if s[1] < _MIN_SINE * s[0] or s[1] / math.sqrt(n_pts) < _MIN_LENGTH_M:
        raise DegenerateGeometryError("the points are collinear")
    n = Vt[2]
    rms = float(np.sqrt(np.mean((X @ n) ** 2)))
    return _make(n, centroid, rms, n_pts)
