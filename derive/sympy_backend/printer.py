"""SymPy matrices to C99 statements: sympy.cse, then a C99 printer restricted to <math.h>.

The common subexpressions become locals w0, w1, ...; a compound base of a power is passed to
cse once more on its own so that x * x prints a local twice. Literals and functions are the
real type's (`emit.Real`: 0.5 or 0.5f, sin or sinf), and the operation count is the printed one.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE

from ..emit import Body as CBody
from ..emit import Real, Target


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
    return CBody(decls, voids + lines, n_ops)
