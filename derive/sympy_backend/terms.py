"""Every model term of a planar tree from the Euler-Lagrange blocks: the same terms as `build_terms`.

D11, vC1, g1 (eq. 13) are the joint-space mass matrix, bias and gravity; D21, vC2, g2 (eq. 15)
the support rows; h_S = D21 dtheta (eq. 4); the base and extremity poses and Jacobians come
from the closed-form kinematics. Every expression is put in its C-friendly form (`trig.compact`).
"""

from __future__ import annotations

import sympy as sp

from ifpc.conventions import G0

from ..config import ConfigError, RobotConfig
from ..model import Tree
from ..specs import Derived, model_terms
from .kinematics import base_frame, extremity_frame, homogeneous
from .lagrange import Clock, com_exact, lagrangian, too_large
from .trig import compact

# Bounds of this backend. The expanded kinetic energy of a body d joints away from the
# support foot has about d^4 terms before reduction, and the derivation time follows their
# sum over the bodies: hrp2_sagittal 2275 (about 6 s), a serial chain of 10 links 25333
# (about 40 s), of 12 links 60710 (over two minutes). Past MAX_COST the derivation is refused
# up front; TIME_BUDGET stops one that runs longer anyway (a slow or loaded machine).
MAX_COST = 30000
TIME_BUDGET = 120.0  # seconds for one derivation


# ---------------------------------------------------------------- the terms ----

def _jacobian(values, theta) -> sp.Matrix:
    return sp.Matrix(len(values), len(theta), lambda r, c: sp.diff(values[r], theta[c]))


def derivation_cost(tree: Tree) -> int:
    """The size estimate that MAX_COST bounds: the sum over bodies of (joints to the support foot)^4."""
    return sum((len(tree.support_path(i)) - 1) ** 4 for i in range(len(tree.bodies)))


def build_terms_sympy(tree: Tree, config: RobotConfig, *, g0: float = G0, budget: float = TIME_BUDGET,
                      max_cost: int = MAX_COST) -> Derived:
    """Every model term of a planar `tree`, derived by Euler-Lagrange in SymPy (same terms as build_terms)."""
    where = str(config.path)
    if not config.planar:
        raise ConfigError(f"{where}: key 'planar': --backend sympy derives sagittal models only "
                          f"(planar = true); use the default CasADi backend for 3D models")
    cost = derivation_cost(tree)
    if cost > max_cost:
        depth = max(len(tree.support_path(i)) - 1 for i in range(len(tree.bodies)))
        raise too_large(where, f"{len(tree.joints)} joints, up to {depth} from the support foot: the Euler-Lagrange "
                                f"derivation would take too long (size estimate {cost} > {max_cost})")
    clock = Clock(budget, where)
    lag = lagrangian(tree, where=where, g0=g0, clock=clock)
    theta, dtheta = lag.theta, lag.dtheta
    bl = lag.blocks

    def out(M, stage):
        M = sp.Matrix(M.shape[0], M.shape[1], lambda r, c: compact(M[r, c]))
        clock.check(f"simplifying {stage}")
        return M

    exprs = {
        "com": out(com_exact(lag), "com"),
        "d21": out(bl["D21"], "d21"),
        "vc2": out(bl["vC2"], "vc2"),
        "g2": out(bl["g2"], "g2"),
        "mass_matrix": out(bl["D11"], "mass_matrix"),
        "bias": out(bl["vC1"], "bias"),
        "gravity": out(bl["g1"], "gravity"),
    }
    # h_S = D21 dtheta (eq. 4's iQ), printed as that product so that it shares D21's entries.
    exprs["momentum"] = exprs["d21"] * dtheta
    B = base_frame(tree, lag.bodies)
    exprs["base_pose"] = out(homogeneous(B.R, B.origin), "base_pose")
    exprs["base_jac"] = out(_jacobian([B.origin[0], B.origin[2], B.alpha], theta), "base_jac")
    ext = {}
    for name in tree.extremities:
        f = extremity_frame(tree, name, theta)
        cols = [tree.bodies[b].joint for b in tree.chains[name]]
        th_c = [theta[j] for j in cols]
        dth_c = sp.Matrix([dtheta[j] for j in cols])
        J = _jacobian([f.origin[0], f.origin[2], f.alpha], th_c)
        v = J * dth_c
        acc = sp.Matrix(3, 1, lambda r, c: sp.Add(*[sp.diff(v[r], t) * dt for t, dt in zip(th_c, dth_c)]))
        ext[name] = (out(homogeneous(f.R, f.origin), f"extremity {name}"), out(J, f"extremity {name}"),
                     out(acc, f"extremity {name}"))
    exprs["extremities"] = ext
    return Derived(theta, dtheta, 3, model_terms(tree, 3, exprs), vstack=sp.Matrix.vstack, zeros=sp.zeros, source=lag)
