"""The trigonometric reduction: products of sines and cosines as single ones of angle sums (exact).

The expanded kinetic energy is brought to a sum of single sines and cosines of angle sums by
the product-to-sum formulas
    cos A cos B = (cos(A - B) + cos(A + B)) / 2,
    sin A sin B = (cos(A - B) - cos(A + B)) / 2,
    sin A cos B = (sin(A + B) + sin(A - B)) / 2,
with exact rational coefficients, so that every cancellation of the Euler-Lagrange terms is exact.
For C, `compact` groups an expression by its sines and cosines and factors each coefficient
(exactly, then normalised so that the printed literals keep ordinary magnitudes).
"""

from __future__ import annotations

import sympy as sp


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
