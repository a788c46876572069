"""The literal Euler-Lagrange derivation of the extended model (section 3, eqs. 11-15).

* T = sum 1/2 m |v_c|^2 + 1/2 I_yy w^2 and V = sum m g0 z_c over the bodies of `kinematics`,
  exact; T is expanded and reduced to single sines and cosines of angle sums (`trig`).
* The Euler-Lagrange equations E = d/dt dL/d dq - dL/dq (L = T - V) give the extended model
  D(q) ddq + vC(q, dq) + g(q) = (tau ; Q_RF) (eq. 12): D = dE/d ddq is the Hessian of T in
  the rates, g = E at dq = ddq = 0, vC = E at ddq = 0 minus g; then xi_RF = dxi_RF = 0 and the
  blocks D11, D12, vC1, g1 (eq. 13) and D21, D22, vC2, g2 (eqs. 14, 15) are read off.
* The rows of xi_RF are (x, z, pitch): the generalized forces of x_RF, z_RF and phi_RF are
  (f_x, f_z, tau_y) at RF, the nt = 3 rows of the CasADi backend.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import sympy as sp

from ifpc.conventions import G0

from ..config import ConfigError
from ..model import Tree
from .kinematics import PlanarBody, exact, planar_bodies
from .trig import trig_square


def too_large(where: str, why: str) -> ConfigError:
    """The error of a model past this backend's bounds, pointing to the CasADi backend."""
    return ConfigError(f"{where}: {why}; the SymPy backend is meant for small planar models: "
                       f"use the CasADi backend (--backend casadi, the default) for this one")


class Clock:
    """The time budget of one derivation: `check(stage)` stops it with a ConfigError once spent."""

    def __init__(self, budget: float, where: str):
        self.budget, self.where = budget, where
        self.t0 = time.perf_counter()

    def check(self, stage: str) -> None:
        if time.perf_counter() - self.t0 > self.budget:
            raise too_large(self.where, f"the SymPy derivation took longer than its {self.budget:g} s budget (stopped after {stage})")


# ------------------------------------------------------------- Euler-Lagrange ----

def diff_terms(expr, v) -> sp.Expr:
    """d expr / d v for a sum of products (of powers, sines and cosines of linear arguments).

    The same as sympy.diff, term by term by the product rule, without building Derivative
    objects (several times faster on the Lagrangian's thousands of terms).
    """
    out = []
    for term in sp.Add.make_args(expr):
        if v not in term.free_symbols:
            continue
        c, facs = term.as_coeff_mul()
        for k, f in enumerate(facs):
            if v not in f.free_symbols:
                continue
            base, e = f.as_base_exp()
            if base == v:
                df = e * v ** (e - 1)
            elif isinstance(f, sp.cos):
                df = -sp.sin(f.args[0]) * sp.diff(f.args[0], v)
            elif isinstance(f, sp.sin):
                df = sp.cos(f.args[0]) * sp.diff(f.args[0], v)
            else:
                df = sp.diff(f, v)
            out.append(c * df * sp.Mul(*facs[:k], *facs[k + 1:]))
    return sp.Add(*out)


@dataclass
class Lagrangian:
    """The extended model (eq. 12) of a planar tree, exact, and its blocks at xi_RF = dxi_RF = 0."""

    theta: sp.Matrix
    dtheta: sp.Matrix
    xi: tuple
    dxi: tuple
    T: sp.Expr
    V: sp.Expr
    D: sp.Matrix               # (n + 3) x (n + 3) at xi = 0 (eq. 12)
    vC: sp.Matrix              # n + 3 at xi = dxi = 0
    g: sp.Matrix               # n + 3 at xi = 0
    bodies: list[PlanarBody]   # at xi = 0
    mass: sp.Expr
    blocks: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.theta.shape[0]


def lagrangian(tree: Tree, *, where: str = "model", g0: float = G0, clock: Clock | None = None) -> Lagrangian:
    """Build T and V, apply the Euler-Lagrange equations, read D, vC, g; evaluate at xi_RF = dxi_RF = 0."""
    clock = clock or Clock(float("inf"), where)
    n = len(tree.joints)
    theta = sp.Matrix(sp.symbols(f"theta0:{n}"))
    dtheta = sp.Matrix(sp.symbols(f"dtheta0:{n}"))
    xi = sp.symbols("x_RF z_RF phi_RF")
    dxi = sp.symbols("dx_RF dz_RF dphi_RF")
    q = list(theta) + list(xi)
    dq = list(dtheta) + list(dxi)
    m = len(q)
    g0e = exact(g0)

    def rate(f):
        return sp.Add(*[sp.diff(f, a) * da for a, da in zip(q, dq)])

    T = sp.S.Zero
    V = sp.S.Zero
    for b in planar_bodies(tree, theta, xi):
        vx, vz, w = rate(b.com[0]), rate(b.com[2]), rate(b.alpha)
        T += sp.expand(b.mass / 2 * (trig_square(vx) + trig_square(vz)) + b.iyy / 2 * w ** 2)
        V += b.mass * g0e * b.com[2]
        clock.check(f"the kinetic energy of body '{b.name}'")

    # E_i = d/dt dL/d dq_i - dL/dq_i with L = T - V (V holds no rates), and
    # d/dt f(q, dq) = sum_k df/dq_k dq_k + df/d dq_k ddq_k.
    # E is linear in ddq: E_i = sum_j D_ij ddq_j + rest_i (eq. 12), where D_ij = dE_i/d ddq_j
    # = d^2 T / d dq_i d dq_j, the Hessian of T in the rates (acc), and rest_i = vC_i + g_i.
    acc, rest = [], []
    for i in range(m):
        p = diff_terms(T, dq[i])
        acc.append([diff_terms(p, dq[k]) for k in range(m)])
        rest.append(sp.Add(*[t * dq[k] for k in range(m) for t in sp.Add.make_args(diff_terms(p, q[k]))])
                    - diff_terms(T, q[i]) + diff_terms(V, q[i]))
        clock.check(f"the Euler-Lagrange equation of {q[i]}")

    at_rest = {v: 0 for v in dq}
    sub = {v: 0 for v in list(xi) + list(dxi)}
    # Every term is a product already: substituting rebuilds the sums and merges like terms.
    D = sp.Matrix(m, m, lambda i, j: acc[i][j].xreplace(sub))
    g = sp.Matrix(m, 1, lambda i, j: rest[i].xreplace(at_rest).xreplace(sub))   # E at dq = ddq = 0
    vC = sp.Matrix(m, 1, lambda i, j: rest[i].xreplace(sub) - g[i])             # E at ddq = 0, minus g
    clock.check("reading D, vC and g")
    bodies = planar_bodies(tree, theta)
    lag = Lagrangian(theta, dtheta, xi, dxi, T, V, D, vC, g, bodies, sp.Add(*[b.mass for b in bodies]))
    # eq. 13 (the n actuated rows) and eq. 14 (the 3 rows of xi_RF); with dxi_RF = ddxi_RF = 0,
    # eq. 15: D21 ddtheta + vC2 + g2 = Q_RF.
    lag.blocks = {"D11": D[:n, :n], "D12": D[:n, n:], "D21": D[n:, :n], "D22": D[n:, n:],
                  "vC1": vC[:n, :], "vC2": vC[n:, :], "g1": g[:n, :], "g2": g[n:, :]}
    return lag


def com_exact(lag: Lagrangian) -> sp.Matrix:
    """r_G = sum m c / m_T in S (x, y, z), exact."""
    return sp.Matrix([sp.expand(sp.Add(*[b.mass * b.com[k] for b in lag.bodies]) / lag.mass) for k in range(3)])
