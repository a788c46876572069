"""Composite rigid-body algorithm on the tree rooted at S: the joint-space inertia D11 (eq. 13)."""

from __future__ import annotations

import casadi as ca

from ..spatial import Inertia
from .kinematics import Kinematics


def crba(kin: Kinematics, composite: list[Inertia]) -> ca.SX:
    """D11 (n x n, symmetric): D11[j, k] = S_j . (Ic_i S_i) for k = joint of body i and j on its path to S.

    World coordinates need no transforms between bodies (Featherstone, Table 6.2 in S axes).
    """
    bodies = kin.tree.bodies
    n = kin.theta.shape[0]
    M = ca.SX.zeros(n, n)
    for i, b in enumerate(bodies):
        if b.joint < 0:
            continue
        F = composite[i].apply(kin.S[i])
        a = i
        while a >= 0 and bodies[a].joint >= 0:
            v = ca.dot(kin.S[a], F)
            M[bodies[a].joint, b.joint] = v
            M[b.joint, bodies[a].joint] = v
            a = bodies[a].parent
    return M
