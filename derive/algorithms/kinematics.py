"""Forward kinematics of the re-rooted tree: each body's frame in its parent's, and in S.

Body i moved by joint j sits at `placement * motion(axis, theta_j)` in its parent's frame:
`X[i]` is that transform (constant placement, one-axis motion, sin and cos of theta_j made
once per joint). The world pose (R_i, p_i) in S follows, and the spatial joint axis in S,
S_i = (o x u ; u) for a revolute joint about the unit u through o, (u ; 0) for a prismatic
one. In the body's own frame the axis is a constant: `S_local[i]`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ..model import Pose, Tree
from ..spatial import Transform, axis_rotation, const


@dataclass
class Kinematics:
    """Symbolic kinematics of every body: local transforms, poses and joint axes in S."""

    tree: Tree
    theta: ca.SX
    dtheta: ca.SX
    X: list = field(default_factory=list)
    R: list = field(default_factory=list)
    p: list = field(default_factory=list)
    S: list = field(default_factory=list)
    S_local: list = field(default_factory=list)
    _trig: dict = field(default_factory=dict)

    def trig(self, j: int) -> tuple[ca.SX, ca.SX]:
        """(cos theta_j, sin theta_j), created once so that every use shares the node."""
        if j not in self._trig:
            self._trig[j] = (ca.cos(self.theta[j]), ca.sin(self.theta[j]))
        return self._trig[j]

    def local(self, i: int) -> Transform:
        """Body i's frame in its parent's frame."""
        b = self.tree.bodies[i]
        E, t = const(b.placement.R), const(b.placement.p)
        if b.kind == "revolute":
            c, s = self.trig(b.joint)
            return Transform(ca.mtimes(E, axis_rotation(b.axis, c, s)), t)
        # prismatic: translation along the placed axis by theta_j
        return Transform(E, t + ca.mtimes(E, const(b.axis)) * self.theta[b.joint])

    def axis_in(self, i: int, R_parent: ca.SX, p: ca.SX) -> ca.SX:
        """Body i's spatial joint axis in a frame where its parent's rotation is R_parent and its origin p."""
        b = self.tree.bodies[i]
        u = ca.mtimes(ca.mtimes(R_parent, const(b.placement.R)), const(b.axis))
        if b.kind == "revolute":
            return ca.vertcat(ca.cross(p, u), u)
        return ca.vertcat(u, ca.SX.zeros(3))

    def joint_transform(self, i: int, R0: ca.SX, p0: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Pose of body i and its spatial joint axis, given its parent's pose (R0, p0) in some frame."""
        R, p = self.X[i].of_pose(R0, p0)
        return R, p, self.axis_in(i, R0, p)

    def run(self) -> "Kinematics":
        for i, b in enumerate(self.tree.bodies):
            if b.parent < 0:
                self.X.append(None)
                self.R.append(ca.SX.eye(3))
                self.p.append(ca.SX.zeros(3))
                self.S.append(None)
                self.S_local.append(None)
                continue
            self.X.append(self.local(i))
            R, p, S = self.joint_transform(i, self.R[b.parent], self.p[b.parent])
            self.R.append(R)
            self.p.append(p)
            self.S.append(S)
            a, zero = const(b.axis), ca.SX.zeros(3)
            self.S_local.append(ca.vertcat(zero, a) if b.kind == "revolute" else ca.vertcat(a, zero))
        return self

    def frame_pose(self, body: int, pose: Pose) -> tuple[ca.SX, ca.SX]:
        """(R, p) in S of a frame attached to `body` at `pose`."""
        return (ca.mtimes(self.R[body], const(pose.R)),
                self.p[body] + ca.mtimes(self.R[body], const(pose.p)))


def homogeneous(R: ca.SX, p: ca.SX) -> ca.SX:
    """The 4x4 homogeneous matrix [[R, p], [0, 1]]."""
    return ca.vertcat(ca.horzcat(R, p), ca.horzcat(ca.SX.zeros(1, 3), ca.SX(1)))
