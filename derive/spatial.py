"""Spatial (6D) algebra on CasADi SX, linear part first (lin:ang), in body (local) or S coordinates.

A motion vector v = (v_O, w): the velocity of the body-fixed point at the origin O of the
frame and the angular velocity. A force vector f = (f, n_O): force and moment about O. A
rigid-body inertia is kept as its ten parameters (m, h = m c, I_O): mass, first moment and
rotational inertia about O (Featherstone, Rigid Body Dynamics Algorithms, ch. 2).

The recursions work in each body's own frame, where the joint axis, the body's inertia and
the placement of its children are constants: `Transform` carries the constant placement
times the one-axis joint motion, and the products below are written so that the exact
zeros and ones of those constants fold away in CasADi (an axis-aligned joint rotates two
coordinates of a vector, an identity placement costs nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def const(a: np.ndarray) -> ca.SX:
    """A constant SX matrix (exact zeros and ones fold away in products)."""
    a = np.atleast_2d(np.asarray(a, float))
    if a.shape[0] == 1 and a.ndim == 2 and a.shape[1] != 1:
        a = a.T
    return ca.SX(ca.DM(a))


def axis_rotation(axis: np.ndarray, c: ca.SX, s: ca.SX) -> ca.SX:
    """Rotation by angle q about a constant unit axis, given c = cos q and s = sin q.

    Axis-aligned joints (the common case) get the explicit matrix; others Rodrigues'
    formula R = I + s [a]x + (1 - c) [a]x^2.
    """
    nz = np.flatnonzero(axis)
    if len(nz) == 1 and abs(abs(axis[nz[0]]) - 1.0) == 0.0:
        k = int(nz[0])
        s = s if axis[k] > 0 else -s
        i, j = (k + 1) % 3, (k + 2) % 3
        R = ca.SX.eye(3)
        R[i, i], R[j, j] = c, c
        R[i, j], R[j, i] = -s, s
        return R
    K = const(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return ca.SX.eye(3) + s * K + (1 - c) * ca.mtimes(K, K)


def point_velocity(v: ca.SX, p: ca.SX) -> ca.SX:
    """(velocity of the point p, angular velocity) from a spatial motion vector at O."""
    return ca.vertcat(v[:3] + ca.cross(v[3:], p), v[3:])


def symmetric(entries) -> ca.SX:
    """The 3x3 symmetric SX matrix of its upper entries {(i, j): value, i <= j} (one node per pair)."""
    out = ca.SX(3, 3)
    for (i, j), v in entries.items():
        out[i, j] = v
        out[j, i] = v
    return out


def rotate_symmetric(Q: ca.SX, I: ca.SX) -> ca.SX:
    """Q I Q^T for a symmetric I, each of the six distinct entries computed once."""
    A = ca.mtimes(Q, I)
    return symmetric({(i, j): ca.dot(A[i, :].T, Q[j, :].T) for i in range(3) for j in range(i, 3)})


@dataclass(frozen=True)
class Transform:
    """Pose of a child frame in its parent frame: x_parent = Q x_child + r."""

    Q: ca.SX
    r: ca.SX

    def rotate(self, v: ca.SX) -> ca.SX:
        """A child-axes 3-vector in parent axes."""
        return ca.mtimes(self.Q, v)

    def unrotate(self, v: ca.SX) -> ca.SX:
        """A parent-axes 3-vector in child axes."""
        return ca.mtimes(self.Q.T, v)

    def force_to_parent(self, f: ca.SX) -> ca.SX:
        """A force (f, n about the child origin) in child axes -> about the parent origin, parent axes."""
        lin = self.rotate(f[:3])
        return ca.vertcat(lin, self.rotate(f[3:]) + ca.cross(self.r, lin))

    def of_pose(self, R: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(R, p) of the child frame given the parent's pose (R, p) in some frame."""
        return ca.mtimes(R, self.Q), p + ca.mtimes(R, self.r)


@dataclass
class Inertia:
    """Rigid-body inertia about the frame origin O: mass m (a number), first moment h = m c, I_O."""

    m: float
    h: ca.SX
    I: ca.SX

    @staticmethod
    def of_body(mass: float, com: np.ndarray, inertia_c: np.ndarray) -> "Inertia":
        """A body's constant inertia in its own frame from its CoM c and its inertia about the CoM:
        I_O = I_c + m (|c|^2 1 - c c^T) (parallel axis theorem)."""
        c = np.asarray(com, float)
        I_O = np.asarray(inertia_c, float) + mass * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        return Inertia(float(mass), const(mass * c), const(0.5 * (I_O + I_O.T)))

    def rotated(self, Q: ca.SX) -> "Inertia":
        """The same inertia in axes turned by Q (x_new = Q x), about the same origin."""
        return Inertia(self.m, ca.mtimes(Q, self.h), rotate_symmetric(Q, self.I))

    def shifted(self, r: ca.SX) -> "Inertia":
        """The same inertia about a new origin, same axes, from which the old origin is at r.

        h' = h + m r and I' = I - m [r]x[r]x - [r]x[h]x - [h]x[r]x, where [a]x[b]x = b a^T - (a . b) 1:
        entry (i, j) is -(m r_i r_j + h_i r_j + r_i h_j) off the diagonal and
        sum over k != i of (m r_k^2 + 2 r_k h_k) on it, so only the nonzero entries of r appear.
        """
        m, h = self.m, self.h
        shift = {}
        for i in range(3):
            for j in range(i, 3):
                if i == j:
                    v = sum((m * r[k] * r[k] + 2 * r[k] * h[k] for k in range(3) if k != i), ca.SX(0))
                else:
                    v = -(m * r[i] * r[j] + (h[i] * r[j] + r[i] * h[j]))
                shift[(i, j)] = self.I[i, j] + v
        return Inertia(m, h + m * r, symmetric(shift))

    def __add__(self, other: "Inertia") -> "Inertia":
        return Inertia(self.m + other.m, self.h + other.h, self.I + other.I)

    def apply(self, v: ca.SX) -> ca.SX:
        """The momentum I v = (m v_O - h x w ; h x v_O + I_O w)."""
        vl, w = v[:3], v[3:]
        return ca.vertcat(self.m * vl - ca.cross(self.h, w), ca.cross(self.h, vl) + ca.mtimes(self.I, w))
