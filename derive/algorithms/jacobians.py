"""Frame Jacobians: the base B in S, and each extremity relative to B (eqs. 16-17)."""

from __future__ import annotations

import casadi as ca

from ..model import Frame
from ..spatial import const, motion_cross, point_velocity
from .kinematics import Kinematics, homogeneous


def base_jacobian(kin: Kinematics, base: Frame) -> tuple[ca.SX, ca.SX]:
    """Pose of B in S (4x4) and its twist Jacobian (6 x n): (velocity of B's origin ; angular velocity), S axes."""
    R, p = kin.frame_pose(base.body, base.pose)
    n = kin.theta.shape[0]
    J = ca.SX.zeros(6, n)
    a = base.body
    while kin.tree.bodies[a].joint >= 0:
        J[:, kin.tree.bodies[a].joint] = point_velocity(kin.S[a], p)
        a = kin.tree.bodies[a].parent
    return homogeneous(R, p), J


def extremity_jacobian(kin: Kinematics, base: Frame, frame: Frame, chain: tuple[int, ...]):
    """Pose of the extremity in B, its Jacobian over the chain's joints and J' dtheta, all in B axes.

    The chain is run again from B as a fixed root (B xi_i = f(theta_i), section 3.1), which
    gives relative quantities directly. J' dtheta is the origin's classical acceleration
    a_p = A_O + dw x p + w x (V_O + w x p) with (V_O, w) = V and (A_O, dw) = A at ddtheta = 0,
    and the angular part dw.
    """
    bodies = kin.tree.bodies
    inv = base.pose.inverse()
    R = {base.body: const(inv.R)}
    p = {base.body: const(inv.p)}
    V = {base.body: ca.SX.zeros(6)}
    A = {base.body: ca.SX.zeros(6)}
    S = {}
    for i in chain:
        par = bodies[i].parent
        R[i], p[i], S[i] = kin.joint_transform(i, R[par], p[par])
        vj = S[i] * kin.dtheta[bodies[i].joint]
        V[i] = V[par] + vj
        A[i] = A[par] + motion_cross(V[i], vj)
    last = chain[-1]
    Re = ca.mtimes(R[last], const(frame.pose.R))
    pe = p[last] + ca.mtimes(R[last], const(frame.pose.p))
    J = ca.horzcat(*[point_velocity(S[i], pe) for i in chain])
    v, w = V[last][:3], V[last][3:]
    a, dw = A[last][:3], A[last][3:]
    acc = a + ca.cross(dw, pe) + ca.cross(w, v + ca.cross(w, pe))
    return homogeneous(Re, pe), J, ca.vertcat(acc, dw)
