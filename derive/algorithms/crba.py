"""Composite rigid-body algorithm on the tree rooted at S: the joint-space inertia D11 (eq. 13) and D21.

Column k of D21 is the joint momentum Ic_i S_i (k = joint of body i) taken to S: about O = RF,
in S axes. D11[j, k] = S_j . (Ic_i S_i) for j the joint of a body on the path from i to S
(Featherstone, Table 6.2): where S_j is a constant axis for the joint itself (body i's turned
frame) and its parent's (the parent's frame, one translation away), elsewhere in S with S_j in
S axes. Joints on different branches give exact zeros.
"""

from __future__ import annotations

import casadi as ca

from ..spatial import Transform
from .ccrba import turned_axis
from .kinematics import Kinematics


def crba(kin: Kinematics, momenta: dict[int, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """(D21 (6 x n), D11 (n x n, symmetric)) from the joint momenta Ic_i S_i in turned frames."""
    bodies = kin.tree.bodies
    n = kin.theta.shape[0]
    M = ca.SX.zeros(n, n)
    cols = [None] * n
    for i, F in momenta.items():
        k = bodies[i].joint
        M[k, k] = ca.dot(turned_axis(kin, i), F)
        # the turned frame has the parent's axes and body i's origin
        lin = ca.mtimes(kin.R[bodies[i].parent], F[:3])
        cols[k] = ca.vertcat(lin, ca.mtimes(kin.R[bodies[i].parent], F[3:]) + ca.cross(kin.p[i], lin))
        a = bodies[i].parent
        while a >= 0 and bodies[a].joint >= 0:
            if a == bodies[i].parent:  # in the parent's frame
                v = ca.dot(kin.S_local[a], Transform(ca.SX.eye(3), kin.X[i].r).force_to_parent(F))
            else:
                v = ca.dot(kin.S[a], cols[k])
            M[bodies[a].joint, k] = v
            M[k, bodies[a].joint] = v
            a = bodies[a].parent
    return ca.horzcat(*cols), M
