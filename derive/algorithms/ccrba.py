"""Composite inertias: the joint momenta Ic_i S_i behind D21 and D11, and the CoM.

Ic_i = the inertia of the subtree moved by body i's joint, in body i's own frame, summed from
the leaves: each child's composite is turned to its parent's axes (about its own origin, where
its joint axis is a constant) and then moved to the parent's origin. The joint momentum
Ic_i S_i is taken in the turned frame, one translation away from the parent's frame, and
carried to S by `crba` (h_S = D21 dtheta, eq. 4's iQ; Q_inertial = D21 ddtheta + vC2, eq. 3, 15).
"""

from __future__ import annotations

import casadi as ca

from ..spatial import Inertia, const
from .kinematics import Kinematics


def composite_inertias(kin: Kinematics) -> tuple[list[Inertia], list[Inertia | None]]:
    """(Ic_i in body i's frame, Ic_i in its parent's axes about body i's origin; None for the root)."""
    bodies = kin.tree.bodies
    comp = [Inertia.of_body(b.mass, b.com, b.inertia) for b in bodies]
    turned: list[Inertia | None] = [None] * len(bodies)
    for i in range(len(comp) - 1, 0, -1):
        turned[i] = comp[i].rotated(kin.X[i].Q)
        parent = bodies[i].parent
        comp[parent] = comp[parent] + turned[i].shifted(kin.X[i].r)
    return comp, turned


def turned_axis(kin: Kinematics, i: int) -> ca.SX:
    """Body i's joint axis in its parent's axes at its origin: (0 ; E a) revolute, (E a ; 0) prismatic."""
    b = kin.tree.bodies[i]
    u, zero = ca.mtimes(const(b.placement.R), const(b.axis)), ca.SX.zeros(3)
    return ca.vertcat(zero, u) if b.kind == "revolute" else ca.vertcat(u, zero)


def joint_momenta(kin: Kinematics, turned: list[Inertia | None]) -> dict[int, ca.SX]:
    """Ic_i S_i in body i's turned frame, by body index (bodies moved by a joint)."""
    return {i: turned[i].apply(turned_axis(kin, i)) for i, b in enumerate(kin.tree.bodies) if b.joint >= 0}


def com(composite: list[Inertia], mass: float) -> ca.SX:
    """r_G = h_total / m_T, in S (the root body's frame is S)."""
    return composite[0].h * (1.0 / mass)
