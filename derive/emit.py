"""CasADi SX expression graphs to straight-line C99 statements.

The algorithm of an SX Function (its instruction list, after common-subexpression
elimination) becomes a graph of single-assignment values (`Graph`), ordered for short live
ranges (`Graph.schedule`) and printed one statement per operation into scalar locals that
are reused once a value is dead. Constants are printed in place. No CasADi runtime, no
globals: the output needs only <math.h>.

A function of more than `SPLIT_ABOVE` operations is cut into parts of about `PART_OPS`
operations, each its own C function (`Body.parts`), called in order by the function itself.
A value that a later part needs is stored in a work array on the caller's stack where it is
computed, and read once by each part that uses it. Small functions keep their values in
registers and compile fast: one function of ten thousand operations leaves the compiler's
register allocator to spill and copy at random, and its code, fetched once per call (there
are no loops), grows by half. In parts the work array is the spill area, read where it is
needed; each part indexes it from its own base so that most offsets fit in a byte (`_Work`),
and the parts compile in a fraction of the time.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, replace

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


# Operations per part of a long function (a part ends where the fewest values cross, within
# a quarter of this). Talos' combined terms with gcc -O2 (benchmarks/derive_benchmark.py): 35 to
# 50 the fastest, 75 to 100 5% slower, one function 1.45x slower; 45 about 0.6% faster than 50
# (2.397 against 2.411 us, builds run alternately), 25 3% slower. Functions up to SPLIT_ABOVE
# operations stay whole: their registers suffice, and calls would only cost.
PART_OPS = 45
SPLIT_ABOVE = 2000
# With `zero_fill`, at least this many exact zeros among the targets let the caller zero them
# at once (a struct assignment, one memset) instead of a store each.
ZERO_FILL_MIN = 256
# Largest outputs x operations table of Graph.schedule (bytes); beyond it outputs go in order.
_SCHEDULE_CELLS = 200_000_000


@dataclass(frozen=True)
class Part:
    """One part of a long function: its local declarations and statements, the inputs and targets
    (by index) it reads and writes, and whether it uses the work array: then it is given a pointer
    to element `work_base` of the array, and its statements index the array from there."""

    decls: list[str]
    lines: list[str]
    inputs: tuple[int, ...]
    targets: tuple[int, ...]
    work: bool
    work_base: int = 0


@dataclass(frozen=True)
class Body:
    """The printed body of one function: local declarations, statements and its operation count.

    With `parts`, `decls` and `lines` are empty: the function declares a work array of `n_work`
    reals and calls the parts in order, each with those of its arguments and the array it uses.
    """

    decls: list[str]
    lines: list[str]
    n_ops: int
    parts: tuple[Part, ...] = ()
    n_work: int = 0
    zero_filled: bool = False   # the caller must zero the targets first (their exact zeros are not written)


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


@dataclass
class Graph:
    """An SX Function's operations as single-assignment values: node k is `op[k](args[k])`.

    `data[k]` is the constant of an OP_CONST node, (input, element) of an OP_INPUT node and
    (output, element) of an OP_OUTPUT node (which stores its one argument).
    """

    op: list[int]
    args: list[tuple[int, ...]]
    data: list

    def __post_init__(self):
        self.users: list[list[int]] = [[] for _ in self.op]
        for k, args in enumerate(self.args):
            for a in dict.fromkeys(args):
                self.users[a].append(k)
        # the sine and the cosine of one value: scheduled together, so that the compiler makes one sincos call of them
        self.twin: dict[int, int] = {}
        for users in self.users:
            sin = [u for u in users if self.op[u] == ca.OP_SIN]
            cos = [u for u in users if self.op[u] == ca.OP_COS]
            if len(sin) == 1 and len(cos) == 1:
                self.twin[sin[0]], self.twin[cos[0]] = cos[0], sin[0]

    @staticmethod
    def of(f: ca.Function) -> "Graph":
        op, args, data = [], [], []
        value = {}  # CasADi work register -> the node it holds
        for k in range(f.n_instructions()):
            code, ins, outs = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
            if code == ca.OP_INPUT:
                args.append(())
                data.append((ins[0], ins[1]))
            elif code == ca.OP_OUTPUT:
                args.append((value[ins[0]],))
                data.append((outs[0], outs[1]))
            elif code == ca.OP_CONST:
                args.append(())
                data.append(f.instruction_constant(k))
            else:
                args.append(tuple(value[i] for i in ins))
                data.append(None)
            op.append(code)
            if code != ca.OP_OUTPUT:
                value[outs[0]] = len(op) - 1
        return Graph(op, args, data)

    def schedule(self) -> list[int]:
        """An order of the nodes for short live ranges: the output needing the fewest operations
        not yet scheduled comes next, with its missing operands depth-first (ties: output order).

        Outputs that share most of their operands then follow each other, and a value is
        computed close to the outputs that use it. Constants are not scheduled (printed in place).
        """
        n = len(self.op)
        outputs = [k for k in range(n) if self.op[k] == ca.OP_OUTPUT]
        counted = [k for k in range(n) if self.op[k] not in (ca.OP_OUTPUT, ca.OP_CONST)]
        done = [self.op[k] == ca.OP_CONST for k in range(n)]
        order: list[int] = []
        if len(outputs) * len(counted) > _SCHEDULE_CELLS:  # too big for the table below: outputs in order
            for k in outputs:
                self._depth_first(k, done, order)
            return order
        column = {k: c for c, k in enumerate(counted)}
        cone = [0] * n  # bit c: the node's value needs counted node c
        for k in range(n):
            bits = 1 << column[k] if k in column else 0
            for a in self.args[k]:
                bits |= cone[a]
            cone[k] = bits
        width = (len(counted) + 7) // 8
        need = np.unpackbits(np.frombuffer(b"".join(cone[k].to_bytes(width, "little") for k in outputs), np.uint8)
                             .reshape(len(outputs), width), axis=1, count=len(counted), bitorder="little")
        remaining = need.sum(axis=1, dtype=np.int64)
        big = np.iinfo(np.int64).max
        for _ in outputs:
            o = int(np.argmin(remaining))
            new = self._depth_first(outputs[o], done, order)
            remaining[o] = big
            cols = [column[k] for k in new if k in column]
            if cols:
                remaining -= need[:, cols].sum(axis=1, dtype=np.int64)
        return order

    def _depth_first(self, root: int, done: list[bool], order: list[int]) -> list[int]:
        """Append `root` and its operands not yet done (post-order) to `order`; return them."""
        start = len(order)
        stack = [(root, 0)]
        while stack:
            k, i = stack.pop()
            if done[k]:
                continue
            if i < len(self.args[k]):
                stack.append((k, i + 1))
                stack.append((self.args[k][i], 0))
                continue
            done[k] = True
            order.append(k)
            t = self.twin.get(k)
            if t is not None and not done[t] and all(done[a] for a in self.args[t]):
                done[t] = True
                order.append(t)
        return order[start:]


def _cuts(g: Graph, order: list[int], part_ops: int, split_above: int) -> list[int]:
    """Positions in `order` where parts start (0 first): none past 0 for at most `split_above`
    operations, else about every `part_ops` operations, at the position within a quarter of that
    where the fewest values cross."""
    n = len(order)
    pos = {k: i for i, k in enumerate(order)}
    crossing = np.zeros(n + 1, np.int64)  # crossing[i]: values defined before i and used at or after i
    for i, k in enumerate(order):
        if g.op[k] in (ca.OP_OUTPUT, ca.OP_CONST, ca.OP_INPUT):
            continue
        last = max((pos[u] for u in g.users[k]), default=i)
        crossing[i + 1] += 1
        crossing[last + 1] -= 1
    crossing = np.cumsum(crossing)
    for i in range(1, n):  # never between the sine and the cosine of one value (Graph.twin)
        if g.twin.get(order[i - 1]) == order[i]:
            crossing[i] = np.iinfo(np.int64).max // 2
    ops = np.cumsum([g.op[k] not in _FREE for k in order])
    if ops[-1] <= max(split_above, part_ops + part_ops // 4):
        return [0]
    cuts = [0]
    while ops[-1] - ops[cuts[-1]] > part_ops + part_ops // 4:
        base = ops[cuts[-1]]
        lo = int(np.searchsorted(ops, base + part_ops - part_ops // 4))
        hi = int(np.searchsorted(ops, base + part_ops + part_ops // 4))
        cuts.append(lo + int(np.argmin(crossing[lo:hi + 1])))
    return cuts


_SLOT_REF = re.compile("\x01([0-9]+)\x02")


def _slot_ref(slot: int) -> str:
    """A work array slot in a statement, indexed from the part's base once that is known."""
    return f"\x01{slot}\x02"


class _Work:
    """Slots of the work array. A value that later parts read takes a dead value's slot near the
    slots its part already uses (else a new slot), and each part indexes the array from the base
    that puts most of its slots within a short displacement: cheaper loads and stores (one byte of
    offset on x86-64 instead of four)."""

    def __init__(self, real: Real):
        self.window = 256 // (8 if real.ctype == "double" else 4)  # slots in the signed byte of x86-64
        self.free: list[int] = []  # sorted
        self.n = 0

    def take(self, near: list[int]) -> int:
        if self.free and near:
            c = sorted(near)[len(near) // 2]
            j = bisect.bisect_left(self.free, c)
            best = min((self.free[i] for i in (j - 1, j) if 0 <= i < len(self.free)), key=lambda s: abs(s - c))
            if abs(best - c) <= self.window:
                self.free.remove(best)
                return best
        self.n += 1
        return self.n - 1

    def give(self, slot: int) -> None:
        bisect.insort(self.free, slot)

    def base(self, used: list[int]) -> int:
        """The base (0 to the array's size) putting the most of the slots `used` within
        [base - window/2, base + window/2)."""
        if not used:
            return 0
        used = sorted(used)
        best, first, lo = 0, 0, 0
        for hi in range(len(used)):
            while used[hi] - used[lo] >= self.window:
                lo += 1
            if hi - lo + 1 > best:
                best, first = hi - lo + 1, used[lo]
        return min(first + self.window // 2, self.n)


class _Printer:
    """The statements of one part, its locals (a dead value's local is reused) and what it touches."""

    def __init__(self, real: Real):
        self.real = real
        self.names: dict[int, str] = {}  # node -> local holding it
        self.free: list[str] = []
        self.n_locals = 0
        self.lines: list[str] = []
        self.inputs: set[int] = set()    # inputs read
        self.targets: set[int] = set()   # targets written
        self.slots: list[int] = []       # work array slots read or written

    def local(self, k: int) -> str:
        """A local for value k: a dead value's, else a new one."""
        if self.free:
            name = self.free.pop()
        else:
            name = f"w{self.n_locals}"
            self.n_locals += 1
        self.names[k] = name
        return name

    def decls(self) -> list[str]:
        names = [f"w{k}" for k in range(self.n_locals)]
        return [f"{self.real.ctype} " + ", ".join(names[i:i + 12]) + ";" for i in range(0, len(names), 12)]


def _rhs(g: Graph, k: int, a: list[str], inputs: list[str], real: Real) -> str:
    op = g.op[k]
    if op == ca.OP_INPUT:
        return f"{inputs[g.data[k][0]]}[{g.data[k][1]}]"
    if op == ca.OP_ASSIGN:
        return a[0]
    if op in _BINARY:
        return f"{a[0]} {_BINARY[op]} {a[1]}"
    if op == ca.OP_NEG:
        return f"-{a[0]}"
    if op == ca.OP_SQ:
        return f"{a[0]} * {a[0]}"
    if op == ca.OP_TWICE:
        return f"{a[0]} + {a[0]}"
    if op == ca.OP_INV:
        return f"{real.literal(1.0)} / {a[0]}"
    if op in _UNARY_FN:
        return f"{real.call(_UNARY_FN[op])}({a[0]})"
    if op in _BINARY_FN:
        return f"{real.call(_BINARY_FN[op])}({a[0]}, {a[1]})"
    raise NotImplementedError(f"CasADi operation {op} has no C translation in ifpc.derive.emit")


def emit(f: ca.Function, inputs: list[str], targets: list[Target], real: Real = DOUBLE,
         zero_fill: bool = False) -> Body:
    """Print `f` as C statements: inputs are the C names of its input vectors, targets its outputs.

    With `zero_fill` the caller can zero the targets at once: then with ZERO_FILL_MIN exact zeros
    or more these are not written (`Body.zero_filled`). A function of more than SPLIT_ABOVE
    operations is cut into parts of about PART_OPS (see `Body`).
    """
    g = Graph.of(f)
    order = g.schedule()
    cuts = _cuts(g, order, PART_OPS, SPLIT_ABOVE) + [len(order)]
    zeros = sum(_is_zero(g, g.args[k][0]) for k in order if g.op[k] == ca.OP_OUTPUT)
    zero_filled = zero_fill and zeros >= ZERO_FILL_MIN
    part_of = {}
    for p in range(len(cuts) - 1):
        for k in order[cuts[p]:cuts[p + 1]]:
            part_of[k] = p
    last_part = {k: max((part_of[u] for u in g.users[k]), default=part_of[k]) for k in order}
    slot: dict[int, int] = {}
    work = _Work(real)
    written = [set() for _ in targets]
    n_ops = 0
    parts = []
    for p in range(len(cuts) - 1):
        seg = order[cuts[p]:cuts[p + 1]]
        last = {}
        for i, k in enumerate(seg):
            for a in g.args[k]:
                last[a] = i
        pr = _Printer(real)

        def arg(x: int) -> str:
            if g.op[x] == ca.OP_CONST:
                text = real.literal(g.data[x])
                return f"({text})" if text.startswith("-") else text
            if x in pr.names:
                return pr.names[x]
            if g.op[x] == ca.OP_INPUT:  # an input read by an earlier part: read it again
                pr.inputs.add(g.data[x][0])
                pr.lines.append(f"{pr.local(x)} = {_rhs(g, x, [], inputs, real)};")
            else:  # computed by an earlier part: read it from the work array
                pr.slots.append(slot[x])
                pr.lines.append(f"{pr.local(x)} = {_slot_ref(slot[x])};")
                if last_part[x] == p:
                    work.give(slot[x])
            return pr.names[x]

        for i, k in enumerate(seg):
            op = g.op[k]
            a = [arg(x) for x in g.args[k]]
            for x in dict.fromkeys(g.args[k]):
                if last[x] == i and g.op[x] != ca.OP_CONST:
                    pr.free.append(pr.names[x])
            if op == ca.OP_OUTPUT:
                t, nz = targets[g.data[k][0]], g.data[k][1]
                lvalue, idx = t.lvalue(nz % t.rows, nz // t.rows)
                written[g.data[k][0]].add(idx)
                if not (zero_filled and _is_zero(g, g.args[k][0])):
                    pr.targets.add(g.data[k][0])
                    pr.lines.append(f"{lvalue} = {a[0]};")
                continue
            if op not in _FREE:
                n_ops += 1
            if op == ca.OP_INPUT:
                pr.inputs.add(g.data[k][0])
            rhs = _rhs(g, k, a, inputs, real)
            pr.lines.append(f"{pr.local(k)} = {rhs};")
            if last_part[k] > p and op != ca.OP_INPUT:
                slot[k] = work.take(pr.slots)
                pr.slots.append(slot[k])
                pr.lines.append(f"{_slot_ref(slot[k])} = {pr.names[k]};")
            if k not in last:  # never used again in this part
                pr.free.append(pr.names[k])
        if not zero_filled and p == len(cuts) - 2:  # the last part writes the zeros nobody wrote
            for j, (t, done) in enumerate(zip(targets, written)):
                for r in range(t.rows):
                    for c in range(t.cols):
                        lvalue, idx = t.lvalue(r, c)
                        if idx not in done:
                            pr.targets.add(j)
                            pr.lines.append(f"{lvalue} = {real.literal(0.0)};")
        parts.append((pr, Part(pr.decls(), pr.lines, tuple(sorted(pr.inputs)), tuple(sorted(pr.targets)), bool(pr.slots))))
    if len(parts) == 1:
        return Body(parts[0][1].decls, parts[0][1].lines, n_ops, zero_filled=zero_filled)
    done = []
    for pr, part in parts:  # the array's size is known: index each part's slots from its base
        base = work.base(pr.slots)
        lines = [_SLOT_REF.sub(lambda m: f"work[{int(m[1]) - base}]", line) for line in part.lines]
        done.append(replace(part, lines=lines, work_base=base))
    return Body([], [], n_ops, tuple(done), work.n, zero_filled)


def _is_zero(g: Graph, k: int) -> bool:
    """Node k is the constant +0.0 (what zeroed memory holds)."""
    return g.op[k] == ca.OP_CONST and g.data[k] == 0.0 and np.copysign(1.0, g.data[k]) > 0
