"""The firmware rules (cross_compile.py's docstring) checked on compiled objects and their sources."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .elf import Symbol, nm, writable_bytes
from .loops import generated_loops, have_clang, runtime_loops
from .stack import INDIRECT, find_cycle, read_ci, read_su
from .toolchain import Obj
from .violations import OBJECTS, SOURCE, Rule, Violation

ALLOC = {"malloc", "calloc", "realloc", "free", "_malloc_r", "_calloc_r", "_realloc_r", "_free_r", "alloca"}
# <math.h> functions (double spellings) the objects may call, in double, float and long double
MATH = ("sin cos tan asin acos atan atan2 sinh cosh tanh exp log log10 pow sqrt fabs floor ceil fmod "
        "fmin fmax hypot cbrt expm1 log1p round trunc copysign").split()
ALLOWED_EXTERNAL = {f + s for f in MATH for s in ("", "f", "l")} | {"memcpy", "memset", "memmove"}
ALLOWED_PREFIXES = ("__aeabi_", "__gnu_", "__ARM_")
# run-time helpers of double arithmetic (software double: the FPU is single precision)
DOUBLE_HELPERS = ("__aeabi_d", "__aeabi_f2d", "__aeabi_i2d", "__aeabi_ui2d", "__aeabi_l2d")
WRITABLE_SYMBOLS = "DdBbCGgSs"   # nm letters of data, bss, common and small-data symbols


@dataclass
class Rules:
    """The firmware-rule findings over a set of objects, and what the stack analysis needs."""

    violations: list[Violation]
    su: dict[str, tuple[int, str]]     # function -> (frame bytes, qualifier); static ones as name@source
    graph: dict[str, set[str]]         # caller -> callees, from -fcallgraph-info
    defined: set[str]
    external: set[str]                 # what the objects call that none of them defines
    loops: dict                        # {"generated": {"loops": n}, "runtime": counts by bound kind or {"skipped": why}}


def check_rules(objs: list[Obj], gen_src: list[Path], rt_src: list[Path], include_dirs: list[Path],
                defines: list[str], real: str = "double") -> Rules:
    """Check every firmware rule on compiled objects, the generated sources and the runtime sources."""
    violations: list[Violation] = []
    su: dict[str, tuple[int, str]] = {}
    graph: dict[str, set[str]] = {}
    defined: set[str] = set()
    undefined: set[str] = set()
    for o in objs:
        syms = nm(o.obj)
        # file-local functions (static) may share a name with another object's: qualify them
        local = {s.name for s in syms if s.type == "t"}
        q = lambda f: f"{f}@{o.source}" if f in local else f  # noqa: E731
        for fn, (size, qual) in read_su(o.su).items():
            su[q(fn)] = (size, qual)
            if qual != "static":
                violations.append(Violation(Rule.VLA, f"{o.source}:{fn}", f"{qual} stack frame ({size} bytes): VLA or alloca"))
        d, e = read_ci(o.ci)
        defined |= {q(f) for f in d}
        for a, cs in e.items():
            graph.setdefault(q(a), set()).update(q(c) for c in cs)
        undefined |= {s.name for s in syms if s.type == "U"}
        violations += [Violation(Rule.GLOBALS, o.source, f"writable symbol '{s.name}' ({s.type})")
                       for s in syms if s.type in WRITABLE_SYMBOLS]
        wb = writable_bytes(o.obj)
        if wb:
            violations.append(Violation(Rule.GLOBALS, o.source, f"{wb} bytes of writable data (.data/.bss)"))
    external = undefined - defined
    for sym in sorted(external):
        if sym in ALLOC:
            violations.append(Violation(Rule.ALLOC, OBJECTS, f"reference {sym}"))
        elif sym not in ALLOWED_EXTERNAL and not sym.startswith(ALLOWED_PREFIXES):
            violations.append(Violation(Rule.REENTRANT, OBJECTS, f"call '{sym}' (not a math, memory or compiler helper function)"))
    if real == "float":
        for sym in sorted(s for s in undefined if s.startswith(DOUBLE_HELPERS) or s in MATH):
            violations.append(Violation(Rule.FLOAT, OBJECTS, f"the float code calls {sym} (double arithmetic)"))
    for a in sorted(a for a, cs in graph.items() if any(c.startswith(INDIRECT) for c in cs)):
        violations.append(Violation(Rule.RECURSION, a, "indirect call (the call graph cannot be checked)"))
    cyc = find_cycle(graph, defined)
    if cyc:
        violations.append(Violation(Rule.RECURSION, OBJECTS, " -> ".join(cyc)))
    gen_loops = [v for src in gen_src for v in generated_loops(src)]
    violations += gen_loops
    loops: dict = {"generated": {"loops": len(gen_loops)}}
    if rt_src and not have_clang():
        loops["runtime"] = {"skipped": "clang not found"}
    elif rt_src:
        counts = {"constant": 0, "invariant": 0}
        src_graph: dict[str, set[str]] = {}
        for src in rt_src:
            r = runtime_loops(src, include_dirs, defines)
            for k in counts:
                counts[k] += r.counts[k]
            violations += r.violations
            for f, cs in r.calls.items():
                src_graph.setdefault(f, set()).update(cs)
        loops["runtime"] = counts
        cyc = find_cycle(src_graph, set(src_graph))
        if cyc:
            violations.append(Violation(Rule.RECURSION, SOURCE, " -> ".join(cyc)))
    return Rules(violations, su, graph, defined, external, loops)


def check_image(symbols: list[Symbol], image: str) -> list[Violation]:
    """The alloc rule on a linked image: none of the allocator's functions was pulled in."""
    return [Violation(Rule.ALLOC, image, f"contains {sym}") for sym in sorted({s.name for s in symbols} & ALLOC)]
