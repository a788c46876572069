"""Recursive Newton-Euler on the tree rooted at S: vC1, g1 (eq. 13) and vC2, g2 (eq. 14-15).

With ddtheta = 0 each body needs the rate of change of its momentum, f_i. The forward pass
carries, in each body's own frame, the classical motion of its origin (angular velocity w,
angular acceleration dw, acceleration a); f_i follows from the Newton-Euler equations at the
body's constant CoM. Summed over a subtree (backward pass, each sum moved to the parent's
frame) and projected on the joint axis it gives vC1; summed over the whole robot it is the
part of Q_RF that depends on the velocities, vC2 = dD21/dt dtheta, in S (the root's frame).
Gravity acts as an upward acceleration g0 e_z of S: g1_j = S_j . Ic_i (g0 e_z ; 0), taken where
S_j is a constant, and g2 = (m_T g0 e_z ; r_G x m_T g0 e_z).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..spatial import Inertia, const
from .ccrba import turned_axis
from .kinematics import Kinematics


@dataclass(frozen=True)
class Motion:
    """Motion of a body frame at ddtheta = 0, in its own axes: w, dw and the acceleration a of its origin."""

    w: ca.SX
    dw: ca.SX
    a: ca.SX

    @staticmethod
    def rest() -> "Motion":
        return Motion(ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3))


def propagate(kin: Kinematics, i: int, parent: Motion) -> Motion:
    """Body i's motion from its parent's (classical Newton-Euler forward step, ddtheta = 0)."""
    b = kin.tree.bodies[i]
    X = kin.X[i]
    qd = const(b.axis) * kin.dtheta[b.joint]
    w = X.unrotate(parent.w)
    dw = X.unrotate(parent.dw)
    a = X.unrotate(parent.a + ca.cross(parent.dw, X.r) + ca.cross(parent.w, ca.cross(parent.w, X.r)))
    if b.kind == "revolute":
        return Motion(w + qd, dw + ca.cross(w, qd), a)
    return Motion(w, dw, a + 2 * ca.cross(w, qd))  # prismatic: the Coriolis term of the sliding origin


def motions(kin: Kinematics) -> list[Motion]:
    """Every body's motion, from the root at rest."""
    out: list[Motion] = []
    for i, b in enumerate(kin.tree.bodies):
        out.append(Motion.rest() if b.parent < 0 else propagate(kin, i, out[b.parent]))
    return out


def body_force(kin: Kinematics, i: int, m: Motion) -> ca.SX:
    """f_i in body i's frame: (m a_c ; I_c dw + w x I_c w + c x m a_c), a_c the acceleration of the CoM c."""
    b = kin.tree.bodies[i]
    c, Ic = const(b.com), const(b.inertia)
    f = b.mass * (m.a + ca.cross(m.dw, c) + ca.cross(m.w, ca.cross(m.w, c)))
    return ca.vertcat(f, ca.mtimes(Ic, m.dw) + ca.cross(m.w, ca.mtimes(Ic, m.w)) + ca.cross(c, f))


def subtree_sums(kin: Kinematics, forces: list[ca.SX]) -> list[ca.SX]:
    """F_i = f_i + sum of F over the children of i, each in its own body's frame (backward pass)."""
    acc = list(forces)
    for i in range(len(acc) - 1, 0, -1):
        parent = kin.tree.bodies[i].parent
        acc[parent] = acc[parent] + kin.X[i].force_to_parent(acc[i])
    return acc


def project(kin: Kinematics, sums: list[ca.SX]) -> ca.SX:
    """tau_j = S_j . F_i for the body i moved by joint j (body i's frame)."""
    tau = [None] * kin.theta.shape[0]
    for i, b in enumerate(kin.tree.bodies):
        if b.joint >= 0:
            tau[b.joint] = ca.dot(kin.S_local[i], sums[i])
    return ca.vertcat(*tau)


def gravity(kin: Kinematics, turned: list[Inertia | None], g0: float) -> ca.SX:
    """g1_j = S_j . Ic_i (a ; 0) for the body i of joint j, in its turned frame (its parent's axes):
    a = g0 R_parent^T e_z is the upward acceleration of S there."""
    tau = [None] * kin.theta.shape[0]
    for i, b in enumerate(kin.tree.bodies):
        if b.joint >= 0:
            a = g0 * kin.R[b.parent][2, :].T
            tau[b.joint] = ca.dot(turned_axis(kin, i), ca.vertcat(turned[i].m * a, ca.cross(turned[i].h, a)))
    return ca.vertcat(*tau)


def rnea(kin: Kinematics, composite: list[Inertia], turned: list[Inertia | None], g0: float) -> dict[str, ca.SX]:
    """vC1, g1 (n) and vC2, g2 (6): the velocity and gravity terms of eqs. 13-14 at the fixed foot,
    from the composite inertias in body frames and turned frames (ccrba.composite_inertias)."""
    bodies = kin.tree.bodies
    mot = motions(kin)
    forces = [ca.SX.zeros(6) if b.parent < 0 else body_force(kin, i, mot[i]) for i, b in enumerate(bodies)]
    fv = subtree_sums(kin, forces)
    ez = ca.SX([0.0, 0.0, g0])
    root = composite[0]
    return {"vc1": project(kin, fv), "g1": gravity(kin, turned, g0), "vc2": fv[0],
            "g2": ca.vertcat(root.m * ez, ca.cross(root.h, ez))}
