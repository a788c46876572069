"""Planar kinematics in SymPy: every body's pose in closed form, with exact coefficients (eq. 11).

* q = (theta, x_RF, z_RF, phi_RF) (eq. 11): the support body is attached to the ground by a
  virtual planar joint at RF, a translation (x_RF, z_RF) along S's x and z followed by a
  rotation phi_RF about S's y axis. Rotation about +y by phi maps e_z to (sin phi, 0, cos phi).
* Every body's CoM (x, z) and pitch angle are written in closed form from the tree's
  placements and axes (planar forward kinematics: hinges about +-y, slides in the x-z plane).
* The model's floats are converted exactly (`exact`) so that every later cancellation is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..model import Pose, Tree

_TOL = 1e-12


# ------------------------------------------------------------------ numbers ----

def exact(x: float) -> sp.Expr:
    """The exact rational value of a float (0 for round-off below 1e-15)."""
    x = float(x)
    if abs(x) < 1e-15:
        return sp.S.Zero
    return sp.Rational(x)


def _y_angle(R: np.ndarray):
    """The angle c of a rotation R = Ry(c), or None if R is not a rotation about y."""
    R = np.asarray(R, float)
    if abs(R[1, 1] - 1.0) > _TOL or max(abs(R[0, 1]), abs(R[1, 0]), abs(R[1, 2]), abs(R[2, 1])) > _TOL:
        return None
    c = float(np.arctan2(R[0, 2], R[0, 0]))
    for value, angle in ((0.0, sp.S.Zero), (np.pi / 2, sp.pi / 2), (-np.pi / 2, -sp.pi / 2), (np.pi, sp.pi), (-np.pi, sp.pi)):
        if abs(c - value) < 1e-14:
            return angle
    return exact(c)


def rot_y(a, v):
    """Ry(a) v: rotation by a about +y (e_z -> (sin a, 0, cos a))."""
    c, s = sp.cos(a), sp.sin(a)
    return (c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


def rot_y_matrix(a) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


# --------------------------------------------------------------- kinematics ----

@dataclass(frozen=True)
class PlanarBody:
    """One body in closed form: pitch angle, frame origin and CoM in S, mass and I_yy (exact)."""

    name: str
    alpha: sp.Expr
    origin: tuple
    com: tuple
    mass: sp.Expr
    iyy: sp.Expr


@dataclass(frozen=True)
class PlanarFrame:
    """A frame in closed form: its pitch angle and origin, and its 3x3 rotation, in some frame."""

    alpha: sp.Expr
    origin: tuple
    R: sp.Matrix


def _child(alpha0, p0, b, theta):
    """Pitch and origin of body b from its parent's (alpha0, p0), in the parent's reference."""
    aj = alpha0 + _y_angle(b.placement.R)
    d = rot_y(alpha0, [exact(v) for v in b.placement.p])
    pj = tuple(p0[k] + d[k] for k in range(3))
    if b.kind == "revolute":
        return aj + int(round(b.axis[1])) * theta[b.joint], pj
    u = rot_y(aj, [exact(v) for v in b.axis])
    return aj, tuple(pj[k] + u[k] * theta[b.joint] for k in range(3))


def planar_bodies(tree: Tree, theta, xi=(0, 0, 0)) -> list[PlanarBody]:
    """Every body in S, the support body placed by xi = (x_RF, z_RF, phi_RF)."""
    x, z, phi = (sp.sympify(v) for v in xi)
    alpha: list = []
    origin: list = []
    out = []
    for b in tree.bodies:
        if b.parent < 0:
            a, p = phi, (x, sp.S.Zero, z)
        else:
            a, p = _child(alpha[b.parent], origin[b.parent], b, theta)
        alpha.append(a)
        origin.append(p)
        c = rot_y(a, [exact(v) for v in b.com])
        out.append(PlanarBody(b.name, a, p, tuple(p[k] + c[k] for k in range(3)), exact(b.mass), exact(b.inertia[1, 1])))
    return out


def _attach(alpha, origin, pose: Pose) -> PlanarFrame:
    c = _y_angle(pose.R)
    d = rot_y(alpha, [exact(v) for v in pose.p])
    p = tuple(origin[k] + d[k] for k in range(3))
    if c is not None:
        return PlanarFrame(alpha + c, p, rot_y_matrix(alpha + c))
    return PlanarFrame(alpha, p, rot_y_matrix(alpha) * sp.Matrix(3, 3, [exact(v) for v in np.ravel(pose.R)]))


def base_frame(tree: Tree, bodies: list[PlanarBody]) -> PlanarFrame:
    """B in S."""
    b = bodies[tree.base.body]
    return _attach(b.alpha, b.origin, tree.base.pose)


def extremity_frame(tree: Tree, name: str, theta) -> PlanarFrame:
    """The extremity frame in B: the chain run from B as a fixed root (B xi_i = f(theta_i))."""
    alpha = {tree.base.body: sp.S.Zero}
    origin = {tree.base.body: (sp.S.Zero,) * 3}
    for i in tree.chains[name]:
        b = tree.bodies[i]
        alpha[i], origin[i] = _child(alpha[b.parent], origin[b.parent], b, theta)
    fr = tree.extremities[name]
    f = _attach(alpha[fr.body], origin[fr.body], fr.pose)
    cb = _y_angle(tree.base.pose.R)
    pb = tree.base.pose.p
    rel = rot_y(-cb, [f.origin[k] - exact(pb[k]) for k in range(3)])
    return PlanarFrame(f.alpha - cb, rel, rot_y_matrix(-cb) * f.R)


def homogeneous(R: sp.Matrix, p) -> sp.Matrix:
    M = sp.zeros(4, 4)
    M[:3, :3] = R
    for k in range(3):
        M[k, 3] = p[k]
    M[3, 3] = 1
    return M
