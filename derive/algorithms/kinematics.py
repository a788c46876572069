"""Forward kinematics of the re-rooted tree in S: body poses, joint axes, velocities, bias accelerations."""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ..model import Pose, Tree
from ..spatial import axis_rotation, const, motion_cross


@dataclass
class Kinematics:
    """Symbolic kinematics of every body, in S (world) coordinates.

    For body i moved by joint j: the pose (R_i, p_i), the spatial joint axis S_i
    (revolute about unit u through o: S = (o x u ; u); prismatic: S = (u ; 0)), the spatial
    velocity V_i = V_parent + S_i dtheta_j and the bias acceleration
    A_i = A_parent + V_i x S_i dtheta_j (the acceleration when ddtheta = 0).
    """

    tree: Tree
    theta: ca.SX
    dtheta: ca.SX
    R: list = field(default_factory=list)
    p: list = field(default_factory=list)
    S: list = field(default_factory=list)
    V: list = field(default_factory=list)
    A: list = field(default_factory=list)
    _trig: dict = field(default_factory=dict)

    def trig(self, j: int) -> tuple[ca.SX, ca.SX]:
        """(cos theta_j, sin theta_j), created once so that every use shares the node."""
        if j not in self._trig:
            self._trig[j] = (ca.cos(self.theta[j]), ca.sin(self.theta[j]))
        return self._trig[j]

    def joint_transform(self, i: int, R0: ca.SX, p0: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Pose of body i and its spatial joint axis, given its parent's pose (R0, p0) in some frame."""
        b = self.tree.bodies[i]
        Rj = ca.mtimes(R0, const(b.placement.R))
        pj = p0 + ca.mtimes(R0, const(b.placement.p))
        u = ca.mtimes(Rj, const(b.axis))
        if b.kind == "revolute":
            c, s = self.trig(b.joint)
            R = ca.mtimes(Rj, axis_rotation(b.axis, c, s))
            return R, pj, ca.vertcat(ca.cross(pj, u), u)
        # prismatic: translation along u by theta_j
        return Rj, pj + u * self.theta[b.joint], ca.vertcat(u, ca.SX.zeros(3))

    def run(self) -> "Kinematics":
        for i, b in enumerate(self.tree.bodies):
            if b.parent < 0:
                self.R.append(ca.SX.eye(3))
                self.p.append(ca.SX.zeros(3))
                self.S.append(None)
                self.V.append(ca.SX.zeros(6))
                self.A.append(ca.SX.zeros(6))
                continue
            R, p, S = self.joint_transform(i, self.R[b.parent], self.p[b.parent])
            vj = S * self.dtheta[b.joint]
            V = self.V[b.parent] + vj
            self.R.append(R)
            self.p.append(p)
            self.S.append(S)
            self.V.append(V)
            self.A.append(self.A[b.parent] + motion_cross(V, vj))
        return self

    def frame_pose(self, body: int, pose: Pose) -> tuple[ca.SX, ca.SX]:
        """(R, p) in S of a frame attached to `body` at `pose`."""
        return (ca.mtimes(self.R[body], const(pose.R)),
                self.p[body] + ca.mtimes(self.R[body], const(pose.p)))


def homogeneous(R: ca.SX, p: ca.SX) -> ca.SX:
    """The 4x4 homogeneous matrix [[R, p], [0, 1]]."""
    return ca.vertcat(ca.horzcat(R, p), ca.horzcat(ca.SX.zeros(1, 3), ca.SX(1)))
