"""The SymPy backend: a planar model derived literally by Euler-Lagrange (section 3, eqs. 11-15).

A second derivation, independent of the CasADi spatial recursions (no CasADi here, and no
recursive dynamics algorithm):

* q = (theta, x_RF, z_RF, phi_RF) (eq. 11): the support body is attached to the ground by a
  virtual planar joint at RF, a translation (x_RF, z_RF) along S's x and z followed by a
  rotation phi_RF about S's y axis. Rotation about +y by phi maps e_z to (sin phi, 0, cos phi).
* Every body's CoM (x, z) and pitch angle are written in closed form from the tree's
  placements and axes (planar forward kinematics: hinges about +-y, slides in the x-z plane).
* T = sum 1/2 m |v_c|^2 + 1/2 I_yy w^2 and V = sum m g0 z_c, with exact rational
  coefficients (the model's floats converted exactly) so that every cancellation is exact.
  T is expanded and brought to a sum of single sines and cosines of angle sums by the
  product-to-sum formulas (the trigonometric reduction).
* The Euler-Lagrange equations E = d/dt dL/d dq - dL/dq (L = T - V) are formed with symbolic
  ddq; D = dE/d ddq (eq. 12), g = E at dq = ddq = 0, vC = E at ddq = 0 minus g; then
  xi_RF = dxi_RF = 0. The rows of xi_RF are (x, z, pitch): the generalized forces of x_RF,
  z_RF and phi_RF are (f_x, f_z, tau_y) at RF, the nt = 3 rows of the CasADi backend.
* For C, every expression is grouped by its sines and cosines, each coefficient is factored
  (exactly, then normalised so that the printed literals keep ordinary magnitudes), and
  `emit_sympy` prints it through sympy.cse and a C99 printer restricted to <math.h>.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE

from .config import ConfigError, RobotConfig
from .emit import Body as CBody
from .emit import Real, Target
from .model import Pose, Tree
from .specs import G0, Derived, model_terms

# Bounds of this backend. The expanded kinetic energy of a body d joints away from the
# support foot has about d^4 terms before reduction, and the derivation time follows their
# sum over the bodies: hrp2_sagittal 2275 (about 6 s), a serial chain of 10 links 25333
# (about 40 s), of 12 links 60710 (over two minutes). Past MAX_COST the derivation is refused
# up front; TIME_BUDGET stops one that runs longer anyway (a slow or loaded machine).
MAX_COST = 30000
TIME_BUDGET = 120.0  # seconds for one derivation
_TOL = 1e-12

ROW_NAMES = ("x", "z", "pitch")


def _too_large(where: str, why: str) -> ConfigError:
    return ConfigError(f"{where}: {why}; the SymPy backend is meant for small planar models: "
                       f"use the CasADi backend (--backend casadi, the default) for this one")


class _Clock:
    """The time budget of one derivation: `check(stage)` stops it with a ConfigError once spent."""

    def __init__(self, budget: float, where: str):
        self.budget, self.where = budget, where
        self.t0 = time.perf_counter()

    def check(self, stage: str) -> None:
        if time.perf_counter() - self.t0 > self.budget:
            raise _too_large(self.where, f"the SymPy derivation took longer than its {self.budget:g} s budget (stopped after {stage})")


# ------------------------------------------------------------------ numbers ----

def exact(x: float) -> sp.Expr:
    """The exact rational value of a float (0 for round-off below 1e-15)."""
    x = float(x)
    if abs(x) < 1e-15:
        return sp.S.Zero
    return sp.Rational(x)


def _y_angle(R: np.ndarray):
    """The angle c of a rotation R = Ry(c), or None if R is not a rotation about y."""
    R = np.asarray(R, float)
    if abs(R[1, 1] - 1.0) > _TOL or max(abs(R[0, 1]), abs(R[1, 0]), abs(R[1, 2]), abs(R[2, 1])) > _TOL:
        return None
    c = float(np.arctan2(R[0, 2], R[0, 0]))
    for value, angle in ((0.0, sp.S.Zero), (np.pi / 2, sp.pi / 2), (-np.pi / 2, -sp.pi / 2), (np.pi, sp.pi), (-np.pi, sp.pi)):
        if abs(c - value) < 1e-14:
            return angle
    return exact(c)


def rot_y(a, v):
    """Ry(a) v: rotation by a about +y (e_z -> (sin a, 0, cos a))."""
    c, s = sp.cos(a), sp.sin(a)
    return (c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


def rot_y_matrix(a) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


# --------------------------------------------------------------- kinematics ----

@dataclass(frozen=True)
class PlanarBody:
    """One body in closed form: pitch angle, frame origin and CoM in S, mass and I_yy (exact)."""

    name: str
    alpha: sp.Expr
    origin: tuple
    com: tuple
    mass: sp.Expr
    iyy: sp.Expr


@dataclass(frozen=True)
class PlanarFrame:
    """A frame in closed form: its pitch angle and origin, and its 3x3 rotation, in some frame."""

    alpha: sp.Expr
    origin: tuple
    R: sp.Matrix


def check_planar(tree: Tree, where: str) -> None:
    """Refuse a tree that does not move in the x-z plane of S, naming the joint or frame."""
    for b in tree.bodies:
        if b.parent < 0:
            continue
        jname = tree.joints[b.joint].name
        if _y_angle(b.placement.R) is None:
            raise ConfigError(f"{where}: joint '{jname}': its placement rotates out of the x-z plane of S; "
                              f"--backend sympy needs a planar model: use the CasADi backend")
        axis = np.asarray(b.axis, float)
        if b.kind == "revolute" and not (abs(abs(axis[1]) - 1.0) < _TOL and abs(axis[0]) < _TOL and abs(axis[2]) < _TOL):
            raise ConfigError(f"{where}: joint '{jname}': axis {np.round(axis, 6).tolist()} is not +-y in S; "
                              f"--backend sympy needs a planar model (hinges about y): use the CasADi backend")
        if b.kind == "prismatic" and abs(axis[1]) > _TOL:
            raise ConfigError(f"{where}: joint '{jname}': slide axis {np.round(axis, 6).tolist()} leaves the x-z plane of S; "
                              f"--backend sympy needs a planar model: use the CasADi backend")
    if _y_angle(tree.base.pose.R) is None:
        raise ConfigError(f"{where}: base frame '{tree.base.name}' is not rotated about y only; "
                          f"--backend sympy needs B's axes in the plane: use the CasADi backend")


def _child(alpha0, p0, b, theta):
    """Pitch and origin of body b from its parent's (alpha0, p0), in the parent's reference."""
    aj = alpha0 + _y_angle(b.placement.R)
    d = rot_y(alpha0, [exact(v) for v in b.placement.p])
    pj = tuple(p0[k] + d[k] for k in range(3))
    if b.kind == "revolute":
        return aj + int(round(b.axis[1])) * theta[b.joint], pj
    u = rot_y(aj, [exact(v) for v in b.axis])
    return aj, tuple(pj[k] + u[k] * theta[b.joint] for k in range(3))


def planar_bodies(tree: Tree, theta, xi=(0, 0, 0)) -> list[PlanarBody]:
    """Every body in S, the support body placed by xi = (x_RF, z_RF, phi_RF)."""
    x, z, phi = (sp.sympify(v) for v in xi)
    alpha: list = []
    origin: list = []
    out = []
    for b in tree.bodies:
        if b.parent < 0:
            a, p = phi, (x, sp.S.Zero, z)
        else:
            a, p = _child(alpha[b.parent], origin[b.parent], b, theta)
        alpha.append(a)
        origin.append(p)
        c = rot_y(a, [exact(v) for v in b.com])
        out.append(PlanarBody(b.name, a, p, tuple(p[k] + c[k] for k in range(3)), exact(b.mass), exact(b.inertia[1, 1])))
    return out


def _attach(alpha, origin, pose: Pose) -> PlanarFrame:
    c = _y_angle(pose.R)
    d = rot_y(alpha, [exact(v) for v in pose.p])
    p = tuple(origin[k] + d[k] for k in range(3))
    if c is not None:
        return PlanarFrame(alpha + c, p, rot_y_matrix(alpha + c))
    return PlanarFrame(alpha, p, rot_y_matrix(alpha) * sp.Matrix(3, 3, [exact(v) for v in np.ravel(pose.R)]))


def base_frame(tree: Tree, bodies: list[PlanarBody]) -> PlanarFrame:
    """B in S."""
    b = bodies[tree.base.body]
    return _attach(b.alpha, b.origin, tree.base.pose)


def extremity_frame(tree: Tree, name: str, theta) -> PlanarFrame:
    """The extremity frame in B: the chain run from B as a fixed root (B xi_i = f(theta_i))."""
    alpha = {tree.base.body: sp.S.Zero}
    origin = {tree.base.body: (sp.S.Zero,) * 3}
    for i in tree.chains[name]:
        b = tree.bodies[i]
        alpha[i], origin[i] = _child(alpha[b.parent], origin[b.parent], b, theta)
    fr = tree.extremities[name]
    f = _attach(alpha[fr.body], origin[fr.body], fr.pose)
    cb = _y_angle(tree.base.pose.R)
    pb = tree.base.pose.p
    rel = rot_y(-cb, [f.origin[k] - exact(pb[k]) for k in range(3)])
    return PlanarFrame(f.alpha - cb, rel, rot_y_matrix(-cb) * f.R)


def homogeneous(R: sp.Matrix, p) -> sp.Matrix:
    M = sp.zeros(4, 4)
    M[:3, :3] = R
    for k in range(3):
        M[k, 3] = p[k]
    M[3, 3] = 1
    return M


# ------------------------------------------------------- trigonometric reduction ----

def _is_trig(f) -> bool:
    return isinstance(f, (sp.sin, sp.cos))


def _product_to_sum(factors: list) -> list[tuple[sp.Expr, sp.Expr]]:
    """A product of sines and cosines as a list of (coefficient, single sine or cosine or 1)."""
    out = [(sp.S.One, sp.S.One)]
    half = sp.Rational(1, 2)
    for f in factors:
        A = f.args[0]
        new = []
        for c, g in out:
            if g == 1:
                new.append((c, f))
                continue
            B = g.args[0]
            if isinstance(f, sp.cos) and isinstance(g, sp.cos):
                new += [(c * half, sp.cos(A - B)), (c * half, sp.cos(A + B))]
            elif isinstance(f, sp.sin) and isinstance(g, sp.sin):
                new += [(c * half, sp.cos(A - B)), (-c * half, sp.cos(A + B))]
            else:
                s, k = (A, B) if isinstance(f, sp.sin) else (B, A)
                new += [(c * half, sp.sin(s + k)), (c * half, sp.sin(s - k))]
        out = new
    return out


def _is_reduced(expr) -> bool:
    """True for a sum of products with no sum inside and at most one (unsquared) sine or cosine each."""
    for term in sp.Add.make_args(expr):
        trig = 0
        for f in sp.Mul.make_args(term):
            base, e = f.as_base_exp()
            if isinstance(base, sp.Add):
                return False
            if _is_trig(base):
                trig += int(e) if e.is_Integer else 2
        if trig > 1:
            return False
    return True


def trig_reduce(expr) -> sp.Expr:
    """Expand and rewrite every product of sines and cosines as a sum of single ones (exact)."""
    if _is_reduced(expr):
        return expr
    terms = []
    for term in sp.Add.make_args(sp.expand(expr)):
        coeff, facs = term.as_coeff_mul()
        trig, rest = [], []
        for f in facs:
            base, e = f.as_base_exp()
            if _is_trig(base) and e.is_Integer and e > 0:
                trig += [base] * int(e)
            else:
                rest.append(f)
        if len(trig) < 2:
            terms.append(term)
            continue
        r = coeff * sp.Mul(*rest)
        terms.extend(c * r * g for c, g in _product_to_sum(trig))
    return sp.Add(*terms)


def _float(x) -> sp.Expr:
    return sp.Float(float(x)) if x != 0 else sp.S.Zero


def to_floats(expr) -> sp.Expr:
    """Every exact number as the nearest double (sp.Float, 53 bits); integers 0 and +-1 kept."""
    reps = {a: _float(a) for a in expr.atoms(sp.Rational) if a not in (0, 1, -1)}
    return expr.xreplace(reps)


def _factor_floats(poly) -> sp.Expr:
    """Factor a polynomial exactly, then give each factor a largest coefficient of 1 (in floats)."""
    if poly.is_Number:
        return _float(poly)
    fac = sp.factor(poly)
    c, factors = fac.as_coeff_mul()
    out = []
    for f in factors:
        base, e = f.as_base_exp()
        if isinstance(base, sp.Add):
            scale = max(abs(t.as_coeff_Mul()[0]) for t in base.args)
            c *= scale ** e
            base = to_floats(sp.expand(base / scale))
        out.append(base ** e)
    return _float(c) * sp.Mul(*out)


def trig_square(v) -> sp.Expr:
    """trig_reduce(v**2) for a sum v of (sine or cosine) x polynomial terms, pair by pair (much faster)."""
    groups: dict = {}
    for term in sp.Add.make_args(sp.expand(v)):
        trig, rest = _split_trig(term)
        groups.setdefault(trig, []).append(rest)
    items = sorted(((t, sp.Add(*r)) for t, r in groups.items()), key=lambda kv: sp.default_sort_key(kv[0]))
    terms = []
    for a, (t1, p1) in enumerate(items):
        for b in range(a, len(items)):
            t2, p2 = items[b]
            prod = sp.Add.make_args(sp.expand(p1 * p2 * (1 if a == b else 2)))
            for c, g in _product_to_sum([t for t in (t1, t2) if t != 1]):
                terms.extend(c * g * x for x in prod)
    return sp.Add(*terms)


def _split_trig(term):
    """(the single sine or cosine of a reduced term or 1, the rest of the term)."""
    trig, rest = sp.S.One, []
    for f in sp.Mul.make_args(term):
        if _is_trig(f) and trig == 1:
            trig = f
        else:
            rest.append(f)
    return trig, sp.Mul(*rest)


def compact(expr) -> sp.Expr:
    """The C-friendly form: grouped by sines and cosines, each coefficient factored; numbers as doubles."""
    expr = trig_reduce(expr)
    if expr == 0:
        return sp.S.Zero
    groups: dict = {}
    for term in sp.Add.make_args(expr):
        trig, rest = _split_trig(term)
        groups.setdefault(trig, []).append(rest)
    return sp.Add(*[trig * _factor_floats(sp.Add(*rest)) for trig, rest in
                    sorted(groups.items(), key=lambda kv: sp.default_sort_key(kv[0]))])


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
    E: list                    # Euler-Lagrange expressions, functions of (q, dq, ddq)
    D: sp.Matrix               # (n + 3) x (n + 3) at xi = 0
    vC: sp.Matrix              # n + 3 at xi = dxi = 0
    g: sp.Matrix               # n + 3 at xi = 0
    bodies: list[PlanarBody]   # at xi = 0
    mass: sp.Expr
    blocks: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.theta.shape[0]


def lagrangian(tree: Tree, *, where: str = "model", g0: float = G0, clock: _Clock | None = None) -> Lagrangian:
    """Build T and V, apply the Euler-Lagrange equations, read D, vC, g; evaluate at xi_RF = dxi_RF = 0."""
    clock = clock or _Clock(float("inf"), where)
    n = len(tree.joints)
    theta = sp.Matrix(sp.symbols(f"theta0:{n}"))
    dtheta = sp.Matrix(sp.symbols(f"dtheta0:{n}"))
    xi = sp.symbols("x_RF z_RF phi_RF")
    dxi = sp.symbols("dx_RF dz_RF dphi_RF")
    q = list(theta) + list(xi)
    dq = list(dtheta) + list(dxi)
    ddq = list(sp.symbols(f"ddq0:{n + 3}"))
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
    # E is linear in ddq: D_ij = dE_i/d ddq_j is read off as the coefficient of ddq_j.
    E, acc, rest = [], [], []
    for i in range(m):
        p = diff_terms(T, dq[i])
        acc.append([diff_terms(p, dq[k]) for k in range(m)])
        rest.append(sp.Add(*[t * dq[k] for k in range(m) for t in sp.Add.make_args(diff_terms(p, q[k]))])
                    - diff_terms(T, q[i]) + diff_terms(V, q[i]))
        E.append(rest[i] + sp.Add(*[a * dd for a, dd in zip(acc[i], ddq)]))
        clock.check(f"the Euler-Lagrange equation of {q[i]}")

    at_rest = {v: 0 for v in dq}
    sub = {v: 0 for v in list(xi) + list(dxi)}
    # Every term is a product already: substituting rebuilds the sums and merges like terms.
    D = sp.Matrix(m, m, lambda i, j: acc[i][j].xreplace(sub))
    g = sp.Matrix(m, 1, lambda i, j: rest[i].xreplace(at_rest).xreplace(sub))
    vC = sp.Matrix(m, 1, lambda i, j: rest[i].xreplace(sub) - g[i])
    clock.check("reading D, vC and g")
    bodies = planar_bodies(tree, theta)
    lag = Lagrangian(theta, dtheta, xi, dxi, T, V, E, D, vC, g, bodies, sp.Add(*[b.mass for b in bodies]))
    lag.blocks = {"D11": D[:n, :n], "D12": D[:n, n:], "D21": D[n:, :n], "D22": D[n:, n:],
                  "vC1": vC[:n, :], "vC2": vC[n:, :], "g1": g[:n, :], "g2": g[n:, :]}
    return lag


def com_exact(lag: Lagrangian) -> sp.Matrix:
    """r_G = sum m c / m_T in S (x, y, z), exact."""
    return sp.Matrix([sp.expand(sp.Add(*[b.mass * b.com[k] for b in lag.bodies]) / lag.mass) for k in range(3)])


def momentum_direct(lag: Lagrangian) -> sp.Matrix:
    """h_S from the bodies: (sum m v_c (x, z) ; sum (r_c x m v_c)_y + I_yy w), exact, at xi = 0."""
    def rate(f):
        return sp.Add(*[sp.diff(f, a) * da for a, da in zip(lag.theta, lag.dtheta)])

    px = pz = L = sp.S.Zero
    for b in lag.bodies:
        vx, vz, w = rate(b.com[0]), rate(b.com[2]), rate(b.alpha)
        px += b.mass * vx
        pz += b.mass * vz
        L += b.mass * (b.com[2] * vx - b.com[0] * vz) + b.iyy * w   # (r x v)_y = r_z v_x - r_x v_z
    return sp.Matrix([trig_reduce(px), trig_reduce(pz), trig_reduce(L)])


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
    check_planar(tree, where)
    cost = derivation_cost(tree)
    if cost > max_cost:
        depth = max(len(tree.support_path(i)) - 1 for i in range(len(tree.bodies)))
        raise _too_large(where, f"{len(tree.joints)} joints, up to {depth} from the support foot: the Euler-Lagrange "
                                f"derivation would take too long (size estimate {cost} > {max_cost})")
    clock = _Clock(budget, where)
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


# ------------------------------------------------------------------- C output ----

_MATH = ("sin", "cos", "tan", "sqrt", "exp", "log", "asin", "acos", "atan", "sinh", "cosh", "tanh", "fabs", "floor", "ceil")


class CPrinter(C99CodePrinter):
    """C99 with only <math.h>: x*x for small integer powers, the literals and functions of `real`."""

    def __init__(self, real: Real, names: dict):
        super().__init__({"strict": False})
        self.real, self.names = real, names

    def _as_ordered_terms(self, expr, order=None):
        """SymPy's order, but a sum starts with a term without a minus when it has one (a - b, not -b + a)."""
        terms = list(super()._as_ordered_terms(expr, order=order))
        for k, t in enumerate(terms):
            if not t.could_extract_minus_sign():
                return [terms[k]] + terms[:k] + terms[k + 1:]
        return terms

    def _print_Symbol(self, expr):
        return self.names.get(expr) or super()._print_Symbol(expr)

    def _print_Number(self, expr):
        return self.real.literal(float(expr))

    _print_Float = _print_Rational = _print_Integer = _print_Zero = _print_One = _print_NegativeOne = _print_Half = _print_Number

    def _print_Pow(self, expr):
        base, e = expr.args
        b = self.parenthesize(base, PRECEDENCE["Mul"] + 1)
        if e.is_Integer and 0 < e <= 8:
            return " * ".join([b] * int(e))
        if e.is_Integer and -8 <= e < 0:
            return f"{self.real.literal(1.0)} / ({' * '.join([b] * int(-e))})"
        if e == sp.Rational(1, 2):
            return f"{self.real.call('sqrt')}({self._print(base)})"
        return f"{self.real.call('pow')}({self._print(base)}, {self._print(e)})"

    def _print_Mul(self, expr):
        c, rest = expr.as_coeff_mul()
        sign = ""
        if c < 0:
            sign, c = "-", -c
        num, den = [], []
        for f in rest:
            base, e = f.as_base_exp()
            if e.is_Integer and e < 0:
                den.append(base ** -e)
            else:
                num.append(f)
        parts = ([] if c == 1 else [self._print(c)]) + [self.parenthesize(f, PRECEDENCE["Mul"]) for f in num]
        text = " * ".join(parts) if parts else self.real.literal(1.0)
        for d in den:
            text += " / " + self.parenthesize(d, PRECEDENCE["Mul"] + 1)
        return sign + text

    def _print_Function(self, expr):
        name = expr.func.__name__
        if name in _MATH:
            return f"{self.real.call(name)}({', '.join(self._print(a) for a in expr.args)})"
        raise NotImplementedError(f"no C translation for {name} in ifpc.derive.sympy_backend")

    for _fn in _MATH:
        locals()[f"_print_{_fn}"] = _print_Function
    del _fn

    def count(self, expr, first: bool = True) -> int:
        """Floating-point operations of `expr` as printed: + - * / and calls, unary minus on a non-literal.

        `first` is False for a term printed after another in a sum (its minus is the subtraction).
        """
        if expr.is_Atom:
            return 0
        if isinstance(expr, sp.Add):
            terms = self._as_ordered_terms(expr, order=None)
            return len(terms) - 1 + sum(self.count(t, k == 0) for k, t in enumerate(terms))
        if isinstance(expr, sp.Mul):
            c, rest = expr.as_coeff_mul()
            den = [f for f in rest if f.as_base_exp()[1].is_Integer and f.as_base_exp()[1] < 0]
            num = [f for f in rest if f not in den]
            ops = max(len(num) - 1, 0) + len(den) + sum(self.count(f) for f in num)
            ops += sum(self.count(f.as_base_exp()[0] ** -f.as_base_exp()[1]) for f in den)
            if abs(c) != 1:
                ops += 1 if num else 0          # the literal's product (its sign is the literal's)
            elif c == -1 and first:
                ops += 1                        # unary minus of a non-literal
            return ops
        if isinstance(expr, sp.Pow):
            base, e = expr.args
            if e.is_Integer and 0 < e <= 8:
                return int(e) - 1 + int(e) * self.count(base)
            if e.is_Integer and -8 <= e < 0:
                return -int(e) + -int(e) * self.count(base)
            return 1 + self.count(base) + self.count(e)
        return 1 + sum(self.count(a) for a in expr.args)


def emit_sympy(input_syms, input_names, exprs, targets: list[Target], real: Real) -> CBody:
    """Print SymPy matrices as C statements into `targets` (row-major), through sympy.cse."""
    names = {}
    for syms, cname in zip(input_syms, input_names):
        for i, s in enumerate(syms):
            names[s] = f"{cname}[{i}]"
    flat, where = [], []
    for k, (M, t) in enumerate(zip(exprs, targets)):
        M = sp.Matrix(M)
        if M.shape != (t.rows, t.cols):
            raise ValueError(f"{t.name}: expression shape {M.shape} != target ({t.rows}, {t.cols})")
        for r in range(t.rows):
            for c in range(t.cols):
                flat.append(sp.sympify(M[r, c]))
                where.append((k, r, c))
    unknown = set().union(*(e.free_symbols for e in flat)) - set(names) if flat else set()
    if unknown:
        raise ValueError(f"free symbols {sorted(map(str, unknown))} are not inputs ({', '.join(input_names)})")
    # The base of a power is printed repeatedly (x * x): pass every compound base to cse once
    # more on its own, so that it becomes a local.
    bases = sorted({p.base for e in flat for p in e.atoms(sp.Pow) if not p.base.is_Atom}, key=sp.default_sort_key)
    reps, reduced = sp.cse(flat + bases, symbols=sp.numbered_symbols("w"), order="canonical")
    reduced = reduced[:len(flat)]
    printer = CPrinter(real, names)
    lines, decl_names, n_ops = [], [], 0
    for sym, value in reps:
        names[sym] = str(sym)
        decl_names.append(str(sym))
        lines.append(f"{sym} = {printer.doprint(value)};")
        n_ops += printer.count(value)
    used = set()
    for e in flat:
        used |= e.free_symbols
    for _, value in reps:
        used |= value.free_symbols
    voids = [f"(void){cname};" for syms, cname in zip(input_syms, input_names) if not any(s in used for s in syms)]
    for (k, r, c), value in zip(where, reduced):
        lvalue, _ = targets[k].lvalue(r, c)
        lines.append(f"{lvalue} = {printer.doprint(value)};")
        n_ops += printer.count(value)
    decls = [f"{real.ctype} " + ", ".join(decl_names[i:i + 12]) + ";" for i in range(0, len(decl_names), 12)]
    return CBody(decls, voids + lines, n_ops, len(decl_names))


# -------------------------------------------------------------------- LaTeX ----

def _latex_numbers(expr, digits: int = 6):
    reps = {a: sp.Float(float(a), digits) for a in expr.atoms(sp.Number) if a not in (0, 1, -1) and not a.is_Integer}
    return expr.xreplace(reps)


def latex_markdown(derived: Derived, tree: Tree, config: RobotConfig, command: str | None = None) -> str:
    """Markdown with the closed-form D21, vC2 and g2 of a planar model (from a SymPy Derived)."""
    terms = {t.name: t for t in derived.terms}
    n = len(tree.joints)
    theta, dtheta = derived.theta, derived.dtheta
    sym_names = {}
    for i in range(n):
        sym_names[theta[i]] = rf"\theta_{{{i}}}"
        sym_names[dtheta[i]] = rf"\dot\theta_{{{i}}}"

    def tex(lhs: str, e) -> str:
        """One display equation, long sums broken over aligned lines (two terms a line)."""
        e = _latex_numbers(e)
        terms = e.as_ordered_terms() if isinstance(e, sp.Add) else [e]
        parts = []
        for k, t in enumerate(terms):
            body = sp.latex(t, symbol_names=sym_names)
            if k and not body.startswith("-"):
                body = "+ " + body
            elif body.startswith("-"):
                body = "- " + body[1:].lstrip()
            parts.append(body)
        if len(parts) <= 2:
            return f"$${lhs} = {' '.join(parts)}$$"
        lines = [" ".join(parts[i:i + 2]) for i in range(0, len(parts), 2)]
        return "$$\\begin{aligned}" + lhs + " = {}& " + " \\\\\n&\\quad ".join(lines) + "\\end{aligned}$$"

    bodies = planar_bodies(tree, theta)
    lines = [
        f"# Closed-form sagittal model of `{config.name}`",
        "",
        f"Generated by `{command or 'ifpc derive CONFIG --backend sympy --latex PATH'}` from "
        f"`{config.model_path.name}`: the planar model derived literally by Euler-Lagrange "
        "(SymPy backend). Do not edit: regenerate it.",
        "",
        "## Symbols",
        "",
        f"* Frame S: the support frame `{config.support_frame}` (the paper's RF), the inertial frame when the foot is flat "
        "(xi_RF = dxi_RF = 0). The model is planar in the x-z plane of S; a pitch is a rotation about +y "
        "(a positive pitch turns e_z towards +x).",
        "* Generalized coordinates (eq. 11): q = (theta, x_RF, z_RF, phi_RF), the support body attached to the "
        "ground by a virtual planar joint at RF. Row order of D21, vC2, g2 (eq. 14): x, z, pitch; their "
        "generalized forces are (f_x, f_z, tau_y) at RF, in N and N m.",
        f"* Gravity g0 = {G0} m/s^2 along -z of S; total mass m_T = {float(sum(b.mass for b in bodies)):.6g} kg.",
        "* Units: angles in rad, rates in rad/s (m and m/s for slides); D21 in kg m (x, z rows) and kg m^2 "
        "(pitch row); vC2 and g2 in N (x, z) and N m (pitch). Numbers are shown to 6 significant digits; the "
        "generated C carries them in full.",
        "",
        "| i | joint | kind | axis in its body frame |",
        "|---|---|---|---|",
    ]
    for i, j in enumerate(tree.joints):
        b = next(b for b in tree.bodies if b.joint == i)
        axis = "+y" if b.kind == "revolute" and b.axis[1] > 0 else "-y" if b.kind == "revolute" else str(np.round(b.axis, 6).tolist())
        lines.append(f"| {i} | `{j.name}` | {j.kind} | {axis} |")
    lines += [
        "",
        "theta_i is `theta[i]` of the generated C; the tree is re-rooted at the support foot, so joints "
        "between the foot and the base turn about -y (reversed).",
        "",
        "Masses (kg) and pitch inertias about each CoM (kg m^2), bodies from the support foot outwards:",
        "",
        "| body | mass | I_yy |",
        "|---|---|---|",
    ]
    for b in tree.bodies:
        lines.append(f"| `{b.name}` | {b.mass:.6g} | {b.inertia[1, 1]:.6g} |")
    lines += ["", "## D21 (eq. 14): Q_RF = D21 ddtheta + vC2 + g2", ""]
    d21 = terms["d21"].outputs[0].expr
    for r, row in enumerate(ROW_NAMES):
        for c in range(n):
            lines += [tex(f"D_{{21}}[\\mathrm{{{row}}}, {c}]", d21[r, c]), ""]
    lines += ["## vC2 (eq. 14): the velocity part of dh_S/dt", ""]
    vc2 = terms["vc2"].outputs[0].expr
    for r, row in enumerate(ROW_NAMES):
        lines += [tex(f"vC_2[\\mathrm{{{row}}}]", vc2[r]), ""]
    lines += ["## g2 (eq. 14)", "",
              "g2 = -Q^g_RF of eq. (2): (0, m_T g0, -m_T g0 x_G) in the rows (x, z, pitch).", ""]
    g2 = terms["g2"].outputs[0].expr
    for r, row in enumerate(ROW_NAMES):
        lines += [tex(f"g_2[\\mathrm{{{row}}}]", g2[r]), ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def write_latex(derived: Derived, tree: Tree, config: RobotConfig, path, command: str | None = None) -> Path:
    """Write `latex_markdown` to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(latex_markdown(derived, tree, config, command), encoding="utf-8")
    return path
