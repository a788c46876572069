"""Spatial (6D) algebra in world coordinates, linear part first (lin:ang), on CasADi SX.

A motion vector v = (v_O, w): the velocity of the body-fixed point at the origin O of S and
the angular velocity. A force vector f = (f, n_O): force and moment about O. A rigid-body
inertia is kept as its ten parameters (m, h = m c, I_O): mass, first moment and rotational
inertia about O (Featherstone, Rigid Body Dynamics Algorithms, ch. 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def vec(values) -> ca.SX:
    """A column SX vector from numbers or SX scalars."""
    return ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v for v in values])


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


def motion_cross(v: ca.SX, m: ca.SX) -> ca.SX:
    """v x m for motion vectors: (w x m_lin + v_O x m_ang ; w x m_ang)."""
    vl, w = v[:3], v[3:]
    ml, ma = m[:3], m[3:]
    return ca.vertcat(ca.cross(w, ml) + ca.cross(vl, ma), ca.cross(w, ma))


def force_cross(v: ca.SX, f: ca.SX) -> ca.SX:
    """v x* f for a force f: (w x f_lin ; v_O x f_lin + w x n_O)."""
    vl, w = v[:3], v[3:]
    fl, fa = f[:3], f[3:]
    return ca.vertcat(ca.cross(w, fl), ca.cross(vl, fl) + ca.cross(w, fa))


def point_velocity(v: ca.SX, p: ca.SX) -> ca.SX:
    """(velocity of the point p, angular velocity) from a spatial motion vector at O."""
    return ca.vertcat(v[:3] + ca.cross(v[3:], p), v[3:])


@dataclass
class Inertia:
    """Rigid-body inertia about O: mass m, first moment h = m c, rotational inertia I_O."""

    m: ca.SX
    h: ca.SX
    I: ca.SX

    @staticmethod
    def of_body(mass: float, com: np.ndarray, inertia_c: np.ndarray, R: ca.SX, p: ca.SX) -> "Inertia":
        """A body's inertia about O given its pose (R, p) in S and CoM data in its own frame.

        c = p + R c_b, I_O = R I_c R^T + m ([c]x^T [c]x)   (parallel axis theorem); only the
        six distinct entries of the symmetric I_O are computed.
        """
        c = p + ca.mtimes(R, const(com))
        h = mass * c
        A = ca.mtimes(R, const(inertia_c))
        I = ca.SX(3, 3)
        hc = ca.dot(h, c)
        for i in range(3):
            for j in range(i, 3):
                # (R I_c R^T)_ij + m |c|^2 delta_ij - m c_i c_j, with m c = h
                v = ca.dot(A[i, :].T, R[j, :].T) - h[i] * c[j]
                if i == j:
                    v = v + hc
                I[i, j] = v
                I[j, i] = v
        return Inertia(ca.SX(mass), h, I)

    def __add__(self, other: "Inertia") -> "Inertia":
        return Inertia(self.m + other.m, self.h + other.h, self.I + other.I)

    def apply(self, v: ca.SX) -> ca.SX:
        """The momentum I v = (m v_O - h x w ; h x v_O + I_O w)."""
        vl, w = v[:3], v[3:]
        return ca.vertcat(self.m * vl - ca.cross(self.h, w), ca.cross(self.h, vl) + ca.mtimes(self.I, w))
