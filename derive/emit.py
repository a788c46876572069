"""CasADi SX expression graphs to straight-line C99 statements.

The algorithm of an SX Function (its instruction list, after common-subexpression
elimination) is printed one statement per instruction, into scalar locals that CasADi's
register allocation already reuses. No CasADi runtime, no work arrays, no globals: the
output needs only <math.h>.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Real:
    """The C floating-point type of the generated code and how its literals and calls are spelled."""

    ctype: str
    suffix: str   # literal suffix and math.h function suffix: "" for double, "f" for float

    def literal(self, value: float) -> str:
        """The shortest literal that reads back as exactly this value of the type."""
        if not np.isfinite(value):
            raise ValueError(f"non-finite constant {value!r} in an expression")
        text = str(np.float32(value)) if self.ctype == "float" else repr(float(value))
        if "." not in text and "e" not in text:
            text += ".0"
        return text + self.suffix

    def call(self, fn: str) -> str:
        return fn + self.suffix


DOUBLE = Real("double", "")
FLOAT = Real("float", "f")

_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_UNARY_FN = {
    ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_SQRT: "sqrt", ca.OP_EXP: "exp",
    ca.OP_LOG: "log", ca.OP_FABS: "fabs", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_ATAN: "atan",
    ca.OP_SINH: "sinh", ca.OP_COSH: "cosh", ca.OP_TANH: "tanh", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil",
}
_BINARY_FN = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax"}
_FREE = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN}


@dataclass(frozen=True)
class Body:
    """The printed body of one function: local declarations, statements and its operation count."""

    decls: list[str]
    lines: list[str]
    n_ops: int


def sx_function(name: str, inputs: list[ca.SX], outputs: list[ca.SX]) -> ca.Function:
    """A CasADi Function with dense outputs and shared subexpressions merged (casadi.cse)."""
    dense = [ca.densify(o) for o in outputs]
    return ca.Function(name, inputs, ca.cse(dense), {"cse": True})


@dataclass(frozen=True)
class Target:
    """Where output element (r, c) goes: name[r * cols + c], or name[b][..] for `blocks` stacked blocks."""

    name: str
    rows: int
    cols: int
    blocks: int = 0

    def lvalue(self, r: int, c: int) -> tuple[str, int]:
        if self.blocks == 0:
            return f"{self.name}[{r * self.cols + c}]", r * self.cols + c
        br = self.rows // self.blocks
        return f"{self.name}[{r // br}][{(r % br) * self.cols + c}]", r * self.cols + c


def emit(f: ca.Function, inputs: list[str], targets: list[Target], real: Real = DOUBLE) -> Body:
    """Print `f` as C statements: inputs are the C names of its input vectors, targets its outputs."""
    n_w = f.sz_w()
    lines: list[str] = []
    written = [set() for _ in targets]
    n_ops = 0
    w = lambda k: f"w{k}"  # noqa: E731
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins, outs = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"{w(outs[0])} = {inputs[ins[0]]}[{ins[1]}];")
        elif op == ca.OP_OUTPUT:
            t = targets[outs[0]]
            lvalue, idx = t.lvalue(outs[1] % t.rows, outs[1] // t.rows)
            written[outs[0]].add(idx)
            lines.append(f"{lvalue} = {w(ins[0])};")
        elif op == ca.OP_CONST:
            lines.append(f"{w(outs[0])} = {real.literal(f.instruction_constant(k))};")
        elif op == ca.OP_ASSIGN:
            lines.append(f"{w(outs[0])} = {w(ins[0])};")
        elif op in _BINARY:
            lines.append(f"{w(outs[0])} = {w(ins[0])} {_BINARY[op]} {w(ins[1])};")
        elif op == ca.OP_NEG:
            lines.append(f"{w(outs[0])} = -{w(ins[0])};")
        elif op == ca.OP_SQ:
            lines.append(f"{w(outs[0])} = {w(ins[0])} * {w(ins[0])};")
        elif op == ca.OP_TWICE:
            lines.append(f"{w(outs[0])} = {w(ins[0])} + {w(ins[0])};")
        elif op == ca.OP_INV:
            lines.append(f"{w(outs[0])} = {real.literal(1.0)} / {w(ins[0])};")
        elif op in _UNARY_FN:
            lines.append(f"{w(outs[0])} = {real.call(_UNARY_FN[op])}({w(ins[0])});")
        elif op in _BINARY_FN:
            lines.append(f"{w(outs[0])} = {real.call(_BINARY_FN[op])}({w(ins[0])}, {w(ins[1])});")
        else:
            raise NotImplementedError(f"CasADi operation {op} has no C translation in ifpc.derive.emit")
        if op not in _FREE:
            n_ops += 1
    for t, done in zip(targets, written):
        for r in range(t.rows):
            for c in range(t.cols):
                lvalue, idx = t.lvalue(r, c)
                if idx not in done:
                    lines.append(f"{lvalue} = {real.literal(0.0)};")
    names = [w(k) for k in range(n_w)]
    decls = [f"{real.ctype} " + ", ".join(names[i:i + 12]) + ";" for i in range(0, n_w, 12)]
    return Body(decls, lines, n_ops)
