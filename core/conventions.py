"""The conventions every layer shares, defined once (drawn out in docs/conventions.md).

* Gravity is -G0 e_z in S (the support sole frame: origin RF, z up, x forward).
* A 6D wrench, momentum or twist is (linear; angular) = (x, y, z, rx, ry, rz); a sagittal model
  keeps PLANAR_ROWS of it, (x, z, pitch about y).
* A sole is a rectangle in its own frame; polygons are (K, 2) arrays of (x, y), counter-clockwise.
* Rotations are 3x3 matrices; their log is Pinocchio's `log3` (robust near pi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

G0 = 9.81
"""Gravity g0, m/s^2."""

PLANAR_ROWS = (0, 2, 4)
"""(x, z, pitch about y): the rows of a 6D (x, y, z, rx, ry, rz) vector that a sagittal model keeps."""


def as_six(v) -> np.ndarray:
    """A copy of a wrench or twist with nt rows (or an nt x n matrix of them) as its 6 rows: a planar one's
    rows embedded at PLANAR_ROWS, the others zero."""
    v = np.array(v, dtype=float)
    if v.shape[0] == 6:
        return v
    out = np.zeros((6,) + v.shape[1:])
    out[list(PLANAR_ROWS)] = v
    return out


def as_rows(v6, nt: int) -> np.ndarray:
    """The nt rows of a 6-row quantity (planar, nt = 3: x, z, pitch)."""
    return v6 if nt == 6 else np.asarray(v6)[list(PLANAR_ROWS)]


@dataclass(frozen=True)
class Sole:
    """A sole rectangle in its own frame (x_back < x_front, y_right < y_left), metres (paper Fig. 3)."""

    x_front: float
    x_back: float
    y_left: float
    y_right: float

    KEYS = ("x_front", "x_back", "y_left", "y_right")

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.KEYS}

    @property
    def centre(self) -> np.ndarray:
        """(x, y) of the rectangle's centre in the sole frame, m."""
        return np.array([0.5 * (self.x_front + self.x_back), 0.5 * (self.y_left + self.y_right)])

    def mirrored(self) -> Sole:
        """The other foot's sole: this one mirrored in y (x-z plane symmetry)."""
        return Sole(self.x_front, self.x_back, -self.y_right, -self.y_left)

    def corners(self, R=None, p=None) -> np.ndarray:
        """(4, 2) counter-clockwise corners (x, y); posed by a rotation R (3x3) and origin p (3,) if given."""
        local = np.array([[self.x_back, self.y_right, 0.0], [self.x_front, self.y_right, 0.0],
                          [self.x_front, self.y_left, 0.0], [self.x_back, self.y_left, 0.0]])
        if R is not None:
            local = local @ np.asarray(R, dtype=float).T + np.asarray(p, dtype=float)
        return local[:, :2]


def convex_hull(points) -> np.ndarray:
    """Counter-clockwise convex hull of 2D points (N, 2) (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(poly, points) -> np.ndarray:
    """Signed Euclidean distance of points (N, 2) to the boundary of a CCW convex polygon (K, 2).

    Positive inside (the distance to the nearest edge), negative outside (minus the distance to
    the polygon, corners included), NaN for a non-finite point. Returns shape (N,).
    """
    poly = np.asarray(poly, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    e = np.roll(poly, -1, axis=0) - poly                              # edges (K, 2)
    length = np.linalg.norm(e, axis=1)
    n_in = np.stack([-e[:, 1], e[:, 0]], axis=1) / length[:, None]    # inward normals of a CCW polygon
    d = p[:, None, :] - poly[None, :, :]                              # (N, K, 2)
    signed = np.einsum("nkc,kc->nk", d, n_in)                         # distance to each edge line, + inside
    inside = np.all(signed >= 0.0, axis=1)
    s = np.clip(np.einsum("nkc,kc->nk", d, e) / length**2, 0.0, 1.0)
    outside = np.linalg.norm(d - s[:, :, None] * e[None, :, :], axis=2).min(axis=1)
    margin = np.where(inside, signed.min(axis=1), -outside)
    return np.where(np.all(np.isfinite(p), axis=1), margin, np.nan)


def zmp_from_wrench(Q6) -> np.ndarray:
    """ZMP (x, y) on the ground z = 0 from ground wrenches about RF (..., 6), eq. 6:
    tau_x = y f_z, tau_y = -x f_z. NaN where f_z = 0."""
    Q6 = np.asarray(Q6, dtype=float)
    fz = Q6[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([-Q6[..., 4] / fz, Q6[..., 3] / fz], axis=-1)


def so3_log(R) -> np.ndarray:
    """w (3,) with R = exp([w]x): Pinocchio's log3, robust near pi."""
    return np.asarray(pin.log3(np.asarray(R, dtype=float)), dtype=float).reshape(3)


def so3_exp(w) -> np.ndarray:
    """The rotation exp([w]x) of a rotation vector w (3,), rad (Pinocchio's exp3, the inverse of so3_log)."""
    return np.asarray(pin.exp3(np.asarray(w, dtype=float).reshape(3)), dtype=float)
