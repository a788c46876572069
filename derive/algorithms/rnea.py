"""Recursive Newton-Euler on the tree rooted at S: vC1, g1 (eq. 13) and vC2, g2 (eq. 14-15).

With ddtheta = 0 each body needs f_i = I_i A_i + V_i x* I_i V_i (the rate of change of its
momentum). Summed over a subtree and projected on the joint axis it gives vC1; summed over
the whole robot it is the part of Q_RF that depends on the velocities: vC2 = dD21/dt dtheta.
Gravity acts as an upward acceleration g0 e_z of S: g1_j = S_j . sum (m g0 e_z ; h x g0 e_z)
and g2 = (m_T g0 e_z ; r_G x m_T g0 e_z).
"""

from __future__ import annotations

import casadi as ca

from ..spatial import Inertia, force_cross
from .kinematics import Kinematics


def velocity_forces(kin: Kinematics, inertias: list[Inertia]) -> list[ca.SX]:
    """f_i = I_i A_i + V_i x* (I_i V_i) for every body (the root's is zero)."""
    out = []
    for i, I in enumerate(inertias):
        if kin.tree.bodies[i].parent < 0:
            out.append(ca.SX.zeros(6))
        else:
            out.append(I.apply(kin.A[i]) + force_cross(kin.V[i], I.apply(kin.V[i])))
    return out


def gravity_forces(inertias: list[Inertia], g0: float) -> list[ca.SX]:
    """The wrench about O that holds each body against gravity: I_i (g0 e_z ; 0)."""
    ez = ca.SX([0.0, 0.0, g0])
    return [ca.vertcat(I.m * ez, ca.cross(I.h, ez)) for I in inertias]


def subtree_sums(kin: Kinematics, forces: list[ca.SX]) -> list[ca.SX]:
    """F_i = f_i + sum of F over the children of i (backward pass)."""
    acc = list(forces)
    for i in range(len(acc) - 1, 0, -1):
        parent = kin.tree.bodies[i].parent
        acc[parent] = acc[parent] + acc[i]
    return acc


def project(kin: Kinematics, sums: list[ca.SX]) -> ca.SX:
    """tau_j = S_j . F_i for the body i moved by joint j."""
    n = kin.theta.shape[0]
    tau = [None] * n
    for i, b in enumerate(kin.tree.bodies):
        if b.joint >= 0:
            tau[b.joint] = ca.dot(kin.S[i], sums[i])
    return ca.vertcat(*tau)


def rnea(kin: Kinematics, inertias: list[Inertia], g0: float) -> dict[str, ca.SX]:
    """vC1, g1 (n) and vC2, g2 (6): the velocity and gravity terms of eqs. 13-14 at the fixed foot."""
    fv = subtree_sums(kin, velocity_forces(kin, inertias))
    fg = subtree_sums(kin, gravity_forces(inertias, g0))
    return {"vc1": project(kin, fv), "g1": project(kin, fg), "vc2": fv[0], "g2": fg[0]}
