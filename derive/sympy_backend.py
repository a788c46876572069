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
from sympy.printing.precedence import PRECEDENCE, precedence

from .config import ConfigError, RobotConfig
from .emit import Body as CBody
from .emit import Real, Target
from .model import Pose, Tree
from .specs import G0, Derived, model_terms

# Bounds of this backend. The closed form of a planar chain grows with the square of its
# depth in terms and the derivation roughly with its fourth power: past these, use CasADi.
MAX_JOINTS = 12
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
            raise _too_large(self.where, f"the SymPy derivation took longer than its {self.budget:g} s budget ({stage})")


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


def trig_reduce(expr) -> sp.Expr:
    """Expand and rewrite every product of sines and cosines as a sum of single ones (exact)."""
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


def _trig_atoms(expr) -> list:
    return sorted(expr.atoms(sp.sin, sp.cos), key=sp.default_sort_key)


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
            scale = max((abs(t.as_coeff_Mul()[0]) for t in base.args), key=lambda v: v)
            c *= scale ** e
            base = to_floats(sp.expand(base / scale))
        out.append(base ** e)
    return _float(c) * sp.Mul(*out)


def compact(expr) -> sp.Expr:
    """The C-friendly form: grouped by sines and cosines, each coefficient factored; numbers as doubles."""
    expr = trig_reduce(expr)
    if expr == 0:
        return sp.S.Zero
    groups = sp.collect(expr, _trig_atoms(expr), evaluate=False)
    return sp.Add(*[(1 if f == 1 else f) * _factor_floats(v) for f, v in
                    sorted(groups.items(), key=lambda kv: sp.default_sort_key(kv[0]))])


# ------------------------------------------------------------- Euler-Lagrange ----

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
        T += trig_reduce(b.mass / 2 * (vx ** 2 + vz ** 2) + b.iyy / 2 * w ** 2)
        V += b.mass * g0e * b.com[2]
        clock.check(f"kinetic energy of body '{b.name}'")
    L = T - V

    # E_i = d/dt dL/d dq_i - dL/dq_i, with d/dt f(q, dq) = sum_k df/dq_k dq_k + df/d dq_k ddq_k.
    # E is linear in ddq: D_ij = dE_i/d ddq_j is read off as the coefficient of ddq_j.
    E, acc, rest = [], [], []
    for i in range(m):
        p = sp.diff(T, dq[i])
        acc.append([sp.diff(p, dq[k]) for k in range(m)])
        rest.append(sp.Add(*[sp.diff(p, q[k]) * dq[k] for k in range(m) if q[k] in p.free_symbols]) - sp.diff(L, q[i]))
        E.append(rest[i] + sp.Add(*[a * dd for a, dd in zip(acc[i], ddq)]))
        clock.check(f"Euler-Lagrange equation of {q[i]}")

    at_rest = {v: 0 for v in dq}
    sub = {v: 0 for v in list(xi) + list(dxi)}
    D = sp.Matrix(m, m, lambda i, j: sp.expand(acc[i][j].xreplace(sub)))
    g = sp.Matrix(m, 1, lambda i, j: sp.expand(rest[i].xreplace(at_rest).xreplace(sub)))
    vC = sp.Matrix(m, 1, lambda i, j: sp.expand(rest[i].xreplace(sub)) - g[i])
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


def build_terms_sympy(tree: Tree, config: RobotConfig, *, g0: float = G0, budget: float = TIME_BUDGET,
                      max_joints: int = MAX_JOINTS) -> Derived:
    """Every model term of a planar `tree`, derived by Euler-Lagrange in SymPy (same terms as build_terms)."""
    where = str(config.path)
    if not config.planar:
        raise ConfigError(f"{where}: key 'planar': --backend sympy derives sagittal models only "
                          f"(planar = true); use the default CasADi backend for 3D models")
    n = len(tree.joints)
    if n > max_joints:
        raise _too_large(where, f"{n} joints: the Euler-Lagrange derivation in SymPy is bounded to {max_joints} joints")
    check_planar(tree, where)
    clock = _Clock(budget, where)
    lag = lagrangian(tree, where=where, g0=g0, clock=clock)
    theta, dtheta = lag.theta, lag.dtheta
    bl = lag.blocks

    def out(M, stage):
        clock.check(stage)
        return sp.Matrix(M.shape[0], M.shape[1], lambda r, c: compact(M[r, c]))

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


def count_ops(expr, in_add: bool = False) -> int:
    """Floating-point operations of `expr` as CPrinter prints it (a negation counts once, unless it is a subtraction)."""
    if expr.is_Atom:
        return 0
    if isinstance(expr, sp.Add):
        return len(expr.args) - 1 + sum(count_ops(a, True) for a in expr.args)
    if isinstance(expr, sp.Mul):
        c, rest = expr.as_coeff_mul()
        ops = len(rest) - 1 + sum(count_ops(a) for a in rest)
        if c == -1:
            ops += 0 if in_add else 1
        elif c != 1:
            ops += 1 + (0 if c > 0 or in_add else 1)
        return ops
    if isinstance(expr, sp.Pow):
        base, e = expr.args
        if e.is_Integer and 0 < e <= 8:
            return int(e) - 1 + count_ops(base)
        if e.is_Integer and -8 <= e < 0:
            return -int(e) + count_ops(base)
        return 1 + count_ops(base) + count_ops(e)
    return 1 + sum(count_ops(a) for a in expr.args)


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
    locals_ = sp.numbered_symbols("w")
    reps, reduced = sp.cse(flat, symbols=locals_, order="canonical")
    printer = CPrinter(real, names)
    lines, decl_names, n_ops = [], [], 0
    for sym, value in reps:
        names[sym] = str(sym)
        decl_names.append(str(sym))
        lines.append(f"{sym} = {printer.doprint(value)};")
        n_ops += count_ops(value)
    used = set()
    for e in flat:
        used |= e.free_symbols
    for _, value in reps:
        used |= value.free_symbols
    voids = [f"(void){cname};" for syms, cname in zip(input_syms, input_names) if not any(s in used for s in syms)]
    for (k, r, c), value in zip(where, reduced):
        lvalue, _ = targets[k].lvalue(r, c)
        lines.append(f"{lvalue} = {printer.doprint(value)};")
        n_ops += count_ops(value)
    decls = [f"{real.ctype} " + ", ".join(decl_names[i:i + 12]) + ";" for i in range(0, len(decl_names), 12)]
    return CBody(decls, voids + lines, n_ops, len(decl_names))


# -------------------------------------------------------------------- LaTeX ----

def _latex_numbers(expr, digits: int = 6):
    reps = {a: sp.Float(float(a), digits) for a in expr.atoms(sp.Number) if a not in (0, 1, -1) and not a.is_Integer}
    return expr.xreplace(reps)


def latex_markdown(derived: Derived, tree: Tree, config: RobotConfig) -> str:
    """Markdown with the closed-form D21, vC2 and g2 of a planar model (from a SymPy Derived)."""
    terms = {t.name: t for t in derived.terms}
    n = len(tree.joints)
    theta, dtheta = derived.theta, derived.dtheta
    sym_names = {}
    for i in range(n):
        sym_names[theta[i]] = rf"\theta_{{{i}}}"
        sym_names[dtheta[i]] = rf"\dot\theta_{{{i}}}"

    def tex(e):
        return sp.latex(_latex_numbers(e), symbol_names=sym_names, mul_symbol="dot")

    bodies = planar_bodies(tree, theta)
    lines = [
        f"# Closed-form sagittal model of `{config.name}`",
        "",
        f"Generated by `ifpc derive {Path(config.path).name} --backend sympy --latex` from "
        f"`{config.model_path.name}`: the planar model derived literally by Euler-Lagrange "
        "(SymPy backend). Do not edit: regenerate it.",
        "",
        "## Symbols",
        "",
        f"* Frame S: the support frame `{config.support_frame}` (RF), the inertial frame when the foot is flat "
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
            lines += [f"$$D_{{21}}[\\mathrm{{{row}}}, {c}] = {tex(d21[r, c])}$$", ""]
    lines += ["## vC2 (eq. 14): the velocity part of dh_S/dt", ""]
    vc2 = terms["vc2"].outputs[0].expr
    for r, row in enumerate(ROW_NAMES):
        lines += [f"$$vC_2[\\mathrm{{{row}}}] = {tex(vc2[r])}$$", ""]
    lines += ["## g2 (eq. 14)", "",
              "g2 = -Q^g_RF of eq. (2): (0, m_T g0, -m_T g0 x_G) in the rows (x, z, pitch).", ""]
    g2 = terms["g2"].outputs[0].expr
    for r, row in enumerate(ROW_NAMES):
        lines += [f"$$g_2[\\mathrm{{{row}}}] = {tex(g2[r])}$$", ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def write_latex(derived: Derived, tree: Tree, config: RobotConfig, path) -> Path:
    """Write `latex_markdown` to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(latex_markdown(derived, tree, config), encoding="utf-8")
    return path
