"""Frame Jacobians: the base B in S, and each extremity relative to B (eqs. 16-17)."""

from __future__ import annotations

import casadi as ca

from ..model import Frame
from ..spatial import const, point_velocity
from .kinematics import Kinematics, homogeneous
from .rnea import Motion, propagate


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
    gives relative quantities directly: poses and joint axes in B for the pose and J, and the
    motion of each chain body in its own frame (B at rest) for J' dtheta, the classical
    acceleration of the extremity's origin and its angular acceleration, turned to B axes.
    """
    bodies = kin.tree.bodies
    inv = base.pose.inverse()
    R = {base.body: const(inv.R)}
    p = {base.body: const(inv.p)}
    mot = {base.body: Motion.rest()}
    S = {}
    for i in chain:
        par = bodies[i].parent
        R[i], p[i], S[i] = kin.joint_transform(i, R[par], p[par])
        mot[i] = propagate(kin, i, mot[par])
    last = chain[-1]
    Re = ca.mtimes(R[last], const(frame.pose.R))
    pe = p[last] + ca.mtimes(R[last], const(frame.pose.p))
    J = ca.horzcat(*[point_velocity(S[i], pe) for i in chain])
    m, o = mot[last], const(frame.pose.p)
    acc = m.a + ca.cross(m.dw, o) + ca.cross(m.w, ca.cross(m.w, o))
    return homogeneous(Re, pe), J, ca.vertcat(ca.mtimes(R[last], acc), ca.mtimes(R[last], m.dw))
