"""Composite inertias about RF: the centroidal-momentum map D21, the momentum h_S and the CoM.

D21[:, j] = Ic_j S_j, Ic_j = sum of the inertias of the subtree moved by joint j (about O = RF,
in S axes), so that h_S = D21 dtheta (eq. 4's iQ) and Q_inertial = D21 ddtheta + vC2 (eq. 3, 15).
"""

from __future__ import annotations

import casadi as ca

from ..spatial import Inertia
from .kinematics import Kinematics


def body_inertias(kin: Kinematics) -> list[Inertia]:
    """Every body's inertia about O in S axes."""
    return [Inertia.of_body(b.mass, b.com, b.inertia, kin.R[i], kin.p[i]) for i, b in enumerate(kin.tree.bodies)]


def composite_inertias(kin: Kinematics, inertias: list[Inertia]) -> list[Inertia]:
    """Ic_i = I_i + sum of Ic over the children of i (backward pass)."""
    comp = list(inertias)
    for i in range(len(comp) - 1, 0, -1):
        parent = kin.tree.bodies[i].parent
        comp[parent] = comp[parent] + comp[i]
    return comp


def ccrba(kin: Kinematics, composite: list[Inertia]) -> ca.SX:
    """D21 (6 x n): column j is Ic_j S_j for the body moved by joint j."""
    n = kin.theta.shape[0]
    cols = [None] * n
    for i, b in enumerate(kin.tree.bodies):
        if b.joint >= 0:
            cols[b.joint] = composite[i].apply(kin.S[i])
    return ca.horzcat(*cols)


def com(composite: list[Inertia], mass: float) -> ca.SX:
    """r_G = h_total / m_T, in S."""
    return composite[0].h / mass
