#!/usr/bin/env python3
"""Cross-compile the generated model code and the IFPC runtime for an ARM Cortex-M4F, measure them
and check the firmware rules.

    python firmware/cross_compile.py                        # both bundled robots, double and float
    python firmware/cross_compile.py --robot talos_rf --real float --json build/firmware/report.json

For each robot (generated/<name>/, and a float folder derived on the fly with `ifpc derive
--real float` into the build folder) and each real type, with Debian's arm-none-eabi-gcc and

    -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2
    -std=c99 -Wall -Wextra -Werror -pedantic -Wdouble-promotion -Wconversion -Wfloat-conversion
    -Werror=vla -ffunction-sections -fdata-sections -fstack-usage -fcallgraph-info=su

it compiles every src/*.c of the folder and runtime/c/*.c (with -DIFPC_REAL=float for a float
folder: the runtime builds in either real type), links a minimal image (firmware/image_main.c: the application's buffers plus a loop
calling <prefix>_terms or ifpc_tick; --gc-sections, newlib-nano's libm) and reports .text,
.data and .bss of the objects and of the image, the caller-owned struct sizes and the worst
stack use. The firmware rules it checks (any violation: exit code 1):

  alloc      no object references malloc, calloc, realloc or free, nor does the linked image
             contain them;
  vla        no variable-length arrays (-Werror=vla) and no dynamic stack frames (every
             -fstack-usage entry is "static": no VLA, no alloca);
  recursion  the call graph of the objects (-fcallgraph-info) and, for the runtime, of its
             source (clang AST, before inlining) has no cycle and no call through a pointer;
  loops      generated code has no loop at all (straight-line code); every runtime loop is a
             counted `for` whose counter (alone, or plus or minus a constant) is compared
             with a bound that is a compile-time constant or a size argument not written in
             the loop, stepping towards it, the counter not written in the body (clang AST);
  globals    no writable data in the objects (.data, .bss and COMMON are empty): no mutable
             globals, no static locals;
  reentrant  the objects call only each other, <math.h> functions, the compiler's run-time
             helpers (__aeabi_*) and memcpy/memset/memmove: together with "globals", every
             function is reentrant (all state is in caller-owned arguments);
  float      a float build does no double arithmetic: its objects (generated code and runtime)
             call no double helper (__aeabi_d*, software double on the single-precision FPU)
             and no double <math.h> function (sin, cos, sqrt, ...), so nothing was promoted to
             double.

Objects are cached by content (source, headers, compiler, flags) under $IFPC_CACHE_DIR/firmware
(default ~/.cache/ifpc/firmware), so a second run takes seconds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RUNTIME_C = REPO / "runtime" / "c"
IMAGE_MAIN = Path(__file__).resolve().parent / "image_main.c"
ROBOTS = {"hrp2_sagittal": REPO / "robots" / "hrp2_sagittal" / "robot.toml",
          "talos_rf": REPO / "robots" / "talos" / "robot.toml"}
REALS = ("double", "float")

PREFIX = os.environ.get("ARM_PREFIX", "arm-none-eabi-")
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-Wconversion",
        "-Wfloat-conversion", "-Werror=vla"]
CFLAGS = CPU + ["-O2"] + WARN + ["-ffunction-sections", "-fdata-sections", "-fstack-usage", "-fcallgraph-info=su"]
LDFLAGS = CPU + ["-O2", "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections",
                 "-Wl,-e,fw_entry"]

# Part the report is judged against.
FLASH_BYTES = 1024 * 1024
RAM_BYTES = 192 * 1024

ALLOC = {"malloc", "calloc", "realloc", "free", "_malloc_r", "_calloc_r", "_realloc_r", "_free_r", "alloca"}
# <math.h> functions (double, float and long double spellings) the objects may call.
_MATH = ("sin cos tan asin acos atan atan2 sinh cosh tanh exp log log10 pow sqrt fabs floor ceil fmod "
         "fmin fmax hypot cbrt expm1 log1p round trunc copysign").split()
ALLOWED_EXTERNAL = {f + s for f in _MATH for s in ("", "f", "l")} | {"memcpy", "memset", "memmove"}
ALLOWED_PREFIXES = ("__aeabi_", "__gnu_", "__ARM_")
WRITABLE_SECTIONS = (".data", ".bss", "COMMON", ".sdata", ".sbss", ".tbss", ".tdata")


class ToolError(RuntimeError):
    """A tool failed (compiler error included): the message names the file."""


def tool(name: str) -> str:
    return PREFIX + name


def have_toolchain() -> bool:
    return shutil.which(tool("gcc")) is not None


def run(cmd: list[str], what: str, cwd=None) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if res.returncode != 0:
        raise ToolError(f"{what}: {' '.join(cmd[:1])} failed:\n{res.stderr.strip()[:4000]}")
    return res.stdout


def cache_root() -> Path:
    env = os.environ.get("IFPC_CACHE_DIR")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ifpc"
    return base / "firmware"


# -- compile --------------------------------------------------------------------------------------

@dataclass
class Obj:
    """One compiled object and its -fstack-usage / -fcallgraph-info outputs."""

    source: str
    kind: str            # "generated" or "runtime"
    obj: Path
    su: Path
    ci: Path


def _compiler_id() -> str:
    return run([tool("gcc"), "--version"], "version").splitlines()[0]


def compile_one(src: Path, kind: str, include_dirs: list[Path], defines: list[str], out_dir: Path) -> Obj:
    """Compile one source (cached by content) into out_dir; returns its object and analysis files."""
    h = hashlib.sha256()
    h.update(_compiler_id().encode())
    h.update(" ".join(CFLAGS + defines).encode())
    h.update(src.name.encode())
    h.update(src.read_bytes())
    for d in include_dirs:
        for p in sorted(d.glob("*.h")):
            h.update(p.name.encode())
            h.update(p.read_bytes())
    key = h.hexdigest()[:24]
    cached = cache_root() / key
    stem = src.stem
    src = src.resolve()
    include_dirs = [Path(d).resolve() for d in include_dirs]
    if not (cached / f"{stem}.o").is_file():
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{stem}-", dir=cached.parent))
        try:
            incs = [f"-I{d}" for d in include_dirs]
            # Compile in tmp so that .su/.ci land there; the source path is absolute.
            run([tool("gcc"), *CFLAGS, *defines, *incs, "-c", str(src), "-o", f"{stem}.o"], src.name, cwd=tmp)
            try:
                tmp.rename(cached)
            except OSError:  # another process won the race
                shutil.rmtree(tmp, ignore_errors=True)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    for ext in (".o", ".su", ".ci"):
        shutil.copyfile(cached / f"{stem}{ext}", out_dir / f"{stem}{ext}")
    return Obj(src.name, kind, out_dir / f"{stem}.o", out_dir / f"{stem}.su", out_dir / f"{stem}.ci")


# -- measurements -----------------------------------------------------------------------------------

def section_sizes(path: Path) -> dict[str, int]:
    """Sizes of the allocated sections of an object or image (size -A), by section name."""
    out = {}
    for line in run([tool("size"), "-A", str(path)], "size").splitlines()[2:]:
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            out[parts[0]] = int(parts[1])
    return out


def berkeley(path: Path) -> dict[str, int]:
    """text (code + read-only data), data and bss, as arm-none-eabi-size prints them."""
    line = run([tool("size"), str(path)], "size").splitlines()[1].split()
    return {"text": int(line[0]), "data": int(line[1]), "bss": int(line[2])}


def writable_bytes(path: Path) -> int:
    return sum(v for k, v in section_sizes(path).items() if k.startswith(WRITABLE_SECTIONS))


def nm(path: Path) -> list[tuple[str, str, int]]:
    """(type letter, name, size) of every symbol."""
    out = []
    for line in run([tool("nm"), "-S", str(path)], "nm").splitlines():
        parts = line.split()
        if len(parts) == 2:            # undefined: "U name"
            out.append((parts[0], parts[1], 0))
        elif len(parts) == 3:          # no size: "addr T name"
            out.append((parts[1], parts[2], 0))
        elif len(parts) == 4:
            out.append((parts[2], parts[3], int(parts[1], 16)))
    return out


def read_su(path: Path) -> dict[str, tuple[int, str]]:
    """-fstack-usage lines "file:line:col:function<TAB>bytes<TAB>qualifier" -> {function: (bytes, qualifier)}."""
    out = {}
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        loc, size, qual = line.rsplit("\t", 2)
        out[loc.rsplit(":", 1)[-1]] = (int(size), qual)
    return out


_CI_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
_CI_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def read_ci(path: Path) -> tuple[set[str], dict[str, set[str]]]:
    """-fcallgraph-info: (functions defined in the object, {caller: callees})."""
    defined, edges = set(), {}
    text = path.read_text()
    for title, label in _CI_NODE.findall(text):
        if "bytes" in label:   # defined here (label carries its stack usage)
            defined.add(title)
    for a, b in _CI_EDGE.findall(text):
        edges.setdefault(a, set()).add(b)
    return defined, edges


_FN = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_CALL = re.compile(r"\t(bl|blx|b|b\.w|b\.n)\t[0-9a-f]+ <([^>+]+)>$")
_PUSH = re.compile(r"\t(push|stmdb\tsp!,|vpush)\s*\{([^}]*)\}")
_SUB = re.compile(r"\tsubw?(?:\.w)?\tsp, (?:sp, )?#(\d+)")


def _reg_count(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(b[1:]) - int(a[1:]) + 1
        elif part:
            n += 1
    return n


def image_frames(elf: Path) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Stack frame estimate and callees of every function of a linked image, from its disassembly
    (push/stmdb/vpush and sub sp of the function; for library code compiled without -fstack-usage)."""
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    cur = None
    for line in run([tool("objdump"), "-d", "--no-show-raw-insn", str(elf)], "objdump").splitlines():
        m = _FN.match(line)
        if m:
            cur = m.group(1)
            frames.setdefault(cur, 0)
            calls.setdefault(cur, set())
            continue
        if cur is None:
            continue
        m = _PUSH.search(line)
        if m:
            n = _reg_count(m.group(2))
            is_d = m.group(1) == "vpush" and "d" in m.group(2)
            frames[cur] += n * (8 if is_d else 4)
        m = _SUB.search(line)
        if m:
            frames[cur] += int(m.group(1))
        m = _CALL.search(line)
        if m and m.group(2) != cur:
            calls[cur].add(m.group(2))
    return frames, calls


def find_cycle(graph: dict[str, set[str]], nodes) -> list[str] | None:
    """A cycle of graph among `nodes` (iterative DFS), or None."""
    state: dict[str, int] = {}
    for root in sorted(nodes):
        if state.get(root):
            continue
        stack = [(root, iter(sorted(graph.get(root, ()))))]
        path = [root]
        state[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
                continue
            if nxt not in nodes:
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(sorted(graph.get(nxt, ())))))
                path.append(nxt)
    return None


def worst_stack(entry: str, frames: dict[str, int], graph: dict[str, set[str]]) -> tuple[int, list[str]]:
    """Largest sum of frames over the call paths from entry (graph must be acyclic from entry)."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, depth: int) -> tuple[int, list[str]]:
        if f in memo:
            return memo[f]
        if depth > 200:
            raise ToolError(f"call chain from {entry} deeper than 200 (a cycle?)")
        best = (0, [])
        for g in graph.get(f, ()):
            s, p = visit(g, depth + 1)
            if s > best[0]:
                best = (s, p)
        memo[f] = (frames.get(f, 0) + best[0], [f] + best[1])
        return memo[f]

    return visit(entry, 0)


# -- loops ------------------------------------------------------------------------------------------

_LOOP_WORDS = re.compile(r"\b(for|while|do|goto)\b")


def strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r'"(\\.|[^"\\])*"', '""', text)


def generated_loops(src: Path) -> list[str]:
    """Loop keywords in a generated source (there must be none: straight-line code)."""
    text = strip_comments(src.read_text())
    return [f"{src.name}: '{m.group(1)}'" for m in _LOOP_WORDS.finditer(text)]


def _kids(n):
    return [c for c in n.get("inner", []) if isinstance(c, dict)]


def _walk(n):
    yield n
    for c in _kids(n):
        yield from _walk(c)


def _strip_casts(n):
    while n.get("kind") in ("ImplicitCastExpr", "ParenExpr", "CStyleCastExpr") and _kids(n):
        n = _kids(n)[0]
    return n


def _ref_id(n):
    n = _strip_casts(n)
    if n.get("kind") == "DeclRefExpr":
        return n["referencedDecl"]["id"], n["referencedDecl"].get("name", "?")
    return None


def _written(body, ident) -> bool:
    """True if the variable ident (decl id) or member name (".name") is assigned, incremented or has its address taken in body."""
    for n in _walk(body):
        k = n.get("kind")
        target = None
        if k in ("BinaryOperator",) and n.get("opcode") == "=":
            target = _kids(n)[0]
        elif k == "CompoundAssignOperator":
            target = _kids(n)[0]
        elif k == "UnaryOperator" and n.get("opcode") in ("++", "--", "&"):
            target = _kids(n)[0]
        if target is None:
            continue
        target = _strip_casts(target)
        if ident.startswith(".") and target.get("kind") == "MemberExpr" and "." + target.get("name", "") == ident:
            return True
        r = _ref_id(target)
        if r and r[0] == ident:
            return True
    return False


def _bound_kind(bound, body) -> str | None:
    """'constant' if the bound is a compile-time constant, 'invariant' if every variable in it is
    not written in the loop, else None."""
    idents = []
    for n in _walk(bound):
        if n.get("kind") == "DeclRefExpr":
            decl = n["referencedDecl"]
            if decl.get("kind") in ("EnumConstantDecl",):
                continue
            idents.append(decl["id"])
        elif n.get("kind") == "MemberExpr":
            idents.append("." + n.get("name", ""))
        elif n.get("kind") in ("CallExpr",):
            return None
    if not idents:
        return "constant"
    return None if any(_written(body, i) for i in idents) else "invariant"


def _check_for(n) -> tuple[str | None, str]:
    init, _, cond, inc, body = (_kids_all(n) + [{}] * 5)[:5]
    if not cond or not inc:
        return None, "no condition or no increment"
    # counter and direction from the increment
    inc_s = _strip_casts(inc)
    if inc_s.get("kind") == "UnaryOperator" and inc_s.get("opcode") in ("++", "--"):
        up = inc_s["opcode"] == "++"
        var = _ref_id(_kids(inc_s)[0])
    elif inc_s.get("kind") == "CompoundAssignOperator" and inc_s.get("opcode") in ("+=", "-="):
        step = _strip_casts(_kids(inc_s)[1])
        if step.get("kind") != "IntegerLiteral" or int(step["value"]) <= 0:
            return None, "step is not a positive integer literal"
        up = inc_s["opcode"] == "+="
        var = _ref_id(_kids(inc_s)[0])
    else:
        return None, "increment is not ++, --, += or -= of a counter"
    if var is None:
        return None, "increment is not on a plain variable"
    # a conjunct of the condition compares the counter with a bound, in the direction of the step
    conjuncts, todo = [], [cond]
    while todo:
        c = _strip_casts(todo.pop())
        if c.get("kind") == "BinaryOperator" and c.get("opcode") == "&&":
            todo.extend(_kids(c))
        else:
            conjuncts.append(c)
    if _written(body, var[0]):
        return None, f"counter '{var[1]}' written in the body"
    best = None
    for c in conjuncts:
        if c.get("kind") != "BinaryOperator" or c.get("opcode") not in ("<", "<=", ">", ">="):
            continue
        lhs, rhs = _kids(c)
        op = c["opcode"]
        if _is_counter(lhs, var):
            bound, less = rhs, op in ("<", "<=")
        elif _is_counter(rhs, var):
            bound, less = lhs, op in (">", ">=")
        else:
            continue
        if less != up:
            continue
        kind = _bound_kind(bound, body)
        if kind == "constant":
            return kind, ""
        best = best or kind
    if best:
        return best, ""
    return None, f"no conjunct bounds counter '{var[1]}' in its direction by a loop-invariant value"


def _is_counter(expr, var) -> bool:
    """expr is the counter, or the counter plus or minus a compile-time constant (i + 4 <= n)."""
    e = _strip_casts(expr)
    if _ref_id(e) == var:
        return True
    if e.get("kind") == "BinaryOperator" and e.get("opcode") in ("+", "-"):
        a, b = _kids(e)
        if _ref_id(a) == var and _bound_kind(b, {}) == "constant":
            return True
        if e["opcode"] == "+" and _ref_id(b) == var and _bound_kind(a, {}) == "constant":
            return True
    return False


def _kids_all(n):
    return list(n.get("inner", []))


def runtime_loops(src: Path, include_dirs: list[Path], defines: list[str]) -> dict:
    """Every loop of a runtime source by clang's AST: counts by bound kind, the violations, and the
    source-level call graph (before any inlining or tail-call optimisation)."""
    clang = shutil.which("clang")
    if clang is None:
        return {"skipped": "clang not found"}
    cmd = [clang, "-std=c99", "-fsyntax-only", "-Xclang", "-ast-dump=json", *defines,
           *[f"-I{d}" for d in include_dirs], str(src)]
    ast = json.loads(run(cmd, f"clang AST of {src.name}"))
    counts = {"constant": 0, "invariant": 0}
    bad = []
    calls: dict[str, list[str]] = {}
    for fn in _kids(ast):
        if fn.get("kind") != "FunctionDecl" or not any(c.get("kind") == "CompoundStmt" for c in _kids(fn)):
            continue
        callees = calls.setdefault(fn.get("name"), [])
        for n in _walk(fn):
            k = n.get("kind")
            if k == "CallExpr" and _kids(n):
                callee = _strip_casts(_kids(n)[0])
                ref = callee.get("referencedDecl", {}) if callee.get("kind") == "DeclRefExpr" else {}
                if ref.get("kind") == "FunctionDecl":
                    callees.append(ref["name"])
                else:
                    bad.append(f"{src.name}:{fn.get('name')}: call through a function pointer")
            line = n.get("range", {}).get("begin", {}).get("line") or n.get("loc", {}).get("line")
            where = f"{src.name}:{fn.get('name')}" + (f":{line}" if line else "")
            if k == "ForStmt":
                kind, why = _check_for(n)
                if kind:
                    counts[kind] += 1
                else:
                    bad.append(f"{where}: for loop: {why}")
            elif k in ("WhileStmt", "DoStmt", "GotoStmt", "IndirectGotoStmt"):
                bad.append(f"{where}: {k} (use a counted for loop)")
    return {"counts": counts, "violations": bad, "calls": {f: sorted(set(c)) for f, c in calls.items()}}


@dataclass
class Rules:
    """The firmware-rule findings over a set of objects, and what the stack analysis needs."""

    violations: list[str]
    su: dict[str, tuple[int, str]]
    graph: dict[str, set[str]]
    defined: set[str]
    external: set[str]
    loops: dict


def check_rules(objs: list[Obj], gen_src: list[Path], rt_src: list[Path], include_dirs: list[Path],
                defines: list[str], real: str = "double") -> Rules:
    """Check the firmware rules (module docstring) on compiled objects and their sources."""
    violations: list[str] = []
    su: dict[str, tuple[int, str]] = {}
    graph: dict[str, set[str]] = {}
    defined: set[str] = set()
    undefined: set[str] = set()
    for o in objs:
        syms = nm(o.obj)
        # file-local functions (static) may share a name with another object's: qualify them
        local = {sym for t, sym, _ in syms if t == "t"}
        q = lambda f: f"{f}@{o.source}" if f in local else f  # noqa: E731
        for fn, (size, qual) in read_su(o.su).items():
            su[q(fn)] = (size, qual)
            if qual != "static":
                violations.append(f"vla: {o.source}: {fn} has a {qual} stack frame ({size} bytes): VLA or alloca")
        d, e = read_ci(o.ci)
        defined |= {q(f) for f in d}
        for a, cs in e.items():
            graph.setdefault(q(a), set()).update(q(c) for c in cs)
        for t, sym, _ in syms:
            if t == "U":
                undefined.add(sym)
            if t in "DdBbCGgSs":
                violations.append(f"globals: {o.source}: writable symbol '{sym}' ({t})")
        wb = writable_bytes(o.obj)
        if wb:
            violations.append(f"globals: {o.source}: {wb} bytes of writable data (.data/.bss)")
    external = undefined - defined
    for sym in sorted(external):
        if sym in ALLOC:
            violations.append(f"alloc: the objects reference {sym}")
        elif sym not in ALLOWED_EXTERNAL and not sym.startswith(ALLOWED_PREFIXES):
            violations.append(f"reentrant: the objects call '{sym}' (not a math, memory or compiler helper function)")
    if real == "float":
        float_undefined = {sym for o in objs if o.kind in ("generated", "runtime") for t, sym, _ in nm(o.obj) if t == "U"}
        doubles = sorted(sym for sym in float_undefined
                         if sym.startswith(("__aeabi_d", "__aeabi_f2d", "__aeabi_i2d", "__aeabi_ui2d", "__aeabi_l2d"))
                         or sym in {f for f in _MATH})
        for sym in doubles:
            violations.append(f"float: the float code calls {sym} (double arithmetic)")
    for a in sorted(a for a, cs in graph.items() if any(c.startswith("__indirect_call") for c in cs)):
        violations.append(f"recursion: {a} makes an indirect call (the call graph cannot be checked)")
    cyc = find_cycle(graph, defined)
    if cyc:
        violations.append(f"recursion: {' -> '.join(cyc)}")
    gen_loops = [x for src in gen_src for x in generated_loops(src)]
    violations += [f"loops: generated code must be straight-line: {x}" for x in gen_loops]
    loops: dict = {"generated": {"loops": len(gen_loops)}}
    if rt_src:
        counts = {"constant": 0, "invariant": 0}
        src_graph: dict[str, set[str]] = {}
        for src in rt_src:
            r = runtime_loops(src, include_dirs, defines)
            if "skipped" in r:
                loops["runtime"] = r
                break
            for k in counts:
                counts[k] += r["counts"][k]
            violations += [f"{'recursion' if 'pointer' in v else 'loops'}: {v}" for v in r["violations"]]
            for f, cs in r["calls"].items():
                src_graph.setdefault(f, set()).update(cs)
        else:
            loops["runtime"] = counts
            cyc = find_cycle(src_graph, set(src_graph))
            if cyc:
                violations.append(f"recursion (in the source): {' -> '.join(cyc)}")
    return Rules(violations, su, graph, defined, external, loops)


# -- one build --------------------------------------------------------------------------------------

@dataclass
class Build:
    robot: str
    real: str
    folder: str
    runtime: str = "absent"           # "built", "absent", or why it was not built
    generated: dict = field(default_factory=dict)
    runtime_size: dict = field(default_factory=dict)
    terms_object: dict = field(default_factory=dict)
    image: dict = field(default_factory=dict)
    structs: dict = field(default_factory=dict)
    stack: dict = field(default_factory=dict)
    loops: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations


def float_folder(robot: str, build_dir: Path) -> Path:
    """generated/<robot> derived again with --real float into the build folder (rewritten only if stale)."""
    from ifpc.derive.codegen import diff_folder, write_folder
    from ifpc.derive.pipeline import derive

    dest = build_dir / f"{robot}-float" / robot
    files = derive(ROBOTS[robot], out=dest, real="float").files
    if diff_folder(files, dest):
        write_folder(files, dest)
    return dest


def runtime_supports(folder: Path, real: str) -> str:
    """'built' if the runtime sources exist and accept this real type, else the reason."""
    if not (RUNTIME_C / "ifpc.c").is_file():
        return "absent (runtime/c/ifpc.c not found)"
    return "built"  # double, or float with -DIFPC_REAL=float


def build(robot: str, real: str, build_dir: Path, jobs: int) -> Build:
    folder = REPO / "generated" / robot if real == "double" else float_folder(robot, build_dir)
    manifest = json.loads((folder / "MANIFEST.json").read_text())
    assert manifest["real"] == real, (folder, manifest["real"])
    name, upper = manifest["robot"]["name"], manifest["robot"]["name"].upper()
    b = Build(robot, real, str(folder))
    out = build_dir / f"{robot}-{real}"
    defines = [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={upper}"] + (["-DIFPC_REAL=float"] if real == "float" else [])
    gen_src = sorted((folder / "src").glob("*.c"))
    b.runtime = runtime_supports(folder, real)
    rt_src = sorted(RUNTIME_C.glob("*.c")) if b.runtime == "built" else []
    jobs_list = [(s, "generated", [folder / "include"], []) for s in gen_src]
    jobs_list += [(s, "runtime", [folder / "include", RUNTIME_C], defines) for s in rt_src]
    # Biggest first, so that the long compiles start at once.
    jobs_list.sort(key=lambda j: -j[0].stat().st_size)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        objs = list(pool.map(lambda j: compile_one(j[0], j[1], j[2], j[3], out / "obj" / j[1]), jobs_list))
    gen = [o for o in objs if o.kind == "generated"]
    rt = [o for o in objs if o.kind == "runtime"]

    def total(os_):
        s = {"text": 0, "data": 0, "bss": 0}
        for o in os_:
            for k, v in berkeley(o.obj).items():
                s[k] += v
        return s

    b.generated = total(gen) | {"objects": len(gen)}
    b.runtime_size = total(rt) | {"objects": len(rt)} if rt else {}
    terms_obj = next(o for o in gen if o.obj.stem == f"{name}_terms")
    b.terms_object = berkeley(terms_obj.obj)

    # -- rules on the objects
    rules = check_rules(objs, gen_src, rt_src, [folder / "include", RUNTIME_C], defines, real)
    violations = rules.violations
    su, graph, defined, external = rules.su, rules.graph, rules.defined, rules.external
    b.loops = rules.loops

    # -- link the image
    with_rt = bool(rt)
    img_dir = out / "image"
    img_dir.mkdir(parents=True, exist_ok=True)
    elf = img_dir / f"{name}_{real}.elf"
    img_real = real
    main_obj = img_dir / "image_main.o"
    run([tool("gcc"), *CPU, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", *defines,
         f"-DFW_REAL={img_real}", f"-DFW_WITH_RUNTIME={int(with_rt)}", f"-I{folder / 'include'}", f"-I{RUNTIME_C}",
         "-c", str(IMAGE_MAIN), "-o", str(main_obj)], "image_main.c")
    run([tool("gcc"), *LDFLAGS, str(main_obj), *[str(o.obj) for o in objs], "-lm",
         f"-Wl,-Map={img_dir / (elf.stem + '.map')}", "-o", str(elf)], f"link {elf.name}")
    img = berkeley(elf)
    syms = nm(elf)
    img_names = {s for _, s, _ in syms}
    for sym in sorted(img_names & ALLOC):
        violations.append(f"alloc: the linked image contains {sym}")
    sizes = {s: n for _, s, n in syms}
    if with_rt:
        b.structs = {k: sizes.get(f"fw_{k}", 0) for k in ("state", "gains", "ref", "out")}
        b.structs["terms (in state)"] = _sizeof_terms(folder, name)
    else:
        b.structs = {"terms": sizes.get("fw_terms", 0)}
    b.image = img | {"with_runtime": with_rt, "flash": img["text"] + img["data"], "ram_static": img["data"] + img["bss"]}

    # -- stack: .su frames for our functions, disassembly estimates for the library ones
    lib_frames, lib_calls = image_frames(elf)
    frames = dict(lib_frames)
    full_graph = {k: set(v) for k, v in lib_calls.items()}
    for fn, (size, _) in su.items():
        frames[fn] = size
    for a, cs in graph.items():
        full_graph[a] = {c for c in cs if not c.startswith("__indirect_call")}
    lib_cycle = find_cycle(full_graph, set(full_graph) - defined)
    # the disassembly estimate (used for the library) against -fstack-usage, on our own functions
    compared = [(f, su[f][0], lib_frames[f]) for f in su if f in lib_frames]
    estimator = {"compared": len(compared), "equal": sum(1 for _, a, e in compared if a == e),
                 "under": [f for f, a, e in compared if e < a]}
    entries = [f"{name}_terms"] + (["ifpc_tick", "ifpc_init", "ifpc_reset"] if with_rt else [])
    b.stack = {"max_frame_generated": max(su[f][0] for f in su if f.startswith(name + "_"))}
    for e in entries:
        own, own_path = worst_stack(e, {f: s for f, (s, _) in su.items()}, graph)
        tot, path = worst_stack(e, frames, full_graph)
        b.stack[e] = {"own": own, "own_path": own_path, "with_library": tot, "path": path}
    if lib_cycle:
        b.stack["library_cycle"] = lib_cycle
    b.stack["estimator"] = estimator
    worst_entry = "ifpc_tick" if with_rt else f"{name}_terms"
    b.stack["worst"] = b.stack[worst_entry]["with_library"]
    ram = b.image["ram_static"] + b.stack["worst"]
    b.image["ram_total"] = ram
    b.checks = {
        "alloc": not any(v.startswith("alloc") for v in violations),
        "vla": not any(v.startswith("vla") for v in violations),
        "recursion": not any(v.startswith("recursion") for v in violations),
        "loops": not any(v.startswith("loops") for v in violations),
        "globals": not any(v.startswith("globals") for v in violations),
        "reentrant": not any(v.startswith("reentrant") for v in violations),
        "float": not any(v.startswith("float") for v in violations),
        "fits_flash": b.image["flash"] <= FLASH_BYTES,
        "fits_ram": ram <= RAM_BYTES,
        "external_calls": sorted(external),
    }
    b.violations = violations
    return b


def _sizeof_terms(folder: Path, name: str) -> int:
    """sizeof(<prefix>_terms_t) on the target, from a probe object's symbol size."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text(f'#include "{name}.h"\n{name}_terms_t fw_probe;\n')
        obj = Path(tmp) / "probe.o"
        run([tool("gcc"), *CPU, "-std=c99", "-fno-common", f"-I{folder / 'include'}", "-c", str(src), "-o", str(obj)], "probe")
        return {s: n for _, s, n in nm(obj)}.get("fw_probe", 0)


# -- report -----------------------------------------------------------------------------------------

def kb(n: int) -> str:
    return f"{n / 1024:.1f} kB"


def markdown(builds: list[Build]) -> str:
    lines = ["| robot | real | generated .text / .data / .bss | runtime .text / .data / .bss | image flash | image RAM (.data + .bss) | worst stack | fits 1 MB / 192 kB |",
             "|---|---|---|---|---|---|---|---|"]
    for b in builds:
        g, r = b.generated, b.runtime_size
        rt = f"{r['text']} / {r['data']} / {r['bss']}" if r else b.runtime
        entry = "ifpc_tick" if b.image["with_runtime"] else f"{b.robot}_terms"
        fit = f"{'yes' if b.checks['fits_flash'] else 'NO'} / {'yes' if b.checks['fits_ram'] else 'NO'}"
        lines.append(f"| {b.robot} | {b.real} | {g['text']} / {g['data']} / {g['bss']} | {rt} | {b.image['flash']} ({kb(b.image['flash'])}) "
                     f"| {b.image['ram_static']} ({kb(b.image['ram_static'])}) | {b.stack['worst']} B ({entry}) | {fit} |")
    return "\n".join(lines)


def text_report(b: Build) -> str:
    out = [f"{b.robot} ({b.real}): {b.folder}",
           f"  generated: {b.generated['objects']} objects, text {b.generated['text']}, data {b.generated['data']}, bss {b.generated['bss']}"
           f"  ({b.robot}_terms.o alone: text {b.terms_object['text']})",
           f"  runtime:   " + (f"text {b.runtime_size['text']}, data {b.runtime_size['data']}, bss {b.runtime_size['bss']}"
                               if b.runtime_size else b.runtime),
           f"  image:     flash {b.image['flash']} ({kb(b.image['flash'])}), RAM .data+.bss {b.image['ram_static']} "
           f"({kb(b.image['ram_static'])}), + worst stack {b.stack['worst']} = {b.image['ram_total']} ({kb(b.image['ram_total'])})",
           f"  structs:   " + ", ".join(f"{k} {v}" for k, v in b.structs.items()),
           f"  stack:     largest generated frame {b.stack['max_frame_generated']} B"]
    est = b.stack["estimator"]
    out.append(f"             (disassembly estimate = -fstack-usage on {est['equal']} of {est['compared']} of our functions"
               f"{', under on ' + ', '.join(est['under']) if est['under'] else ''})")
    for e, s in b.stack.items():
        if isinstance(s, dict) and "own" in s:
            out.append(f"             {e}: {s['own']} B in our code, {s['with_library']} B with library calls ({' > '.join(s['path'])})")
    out.append(f"  loops:     {b.loops}")
    out.append(f"  external calls: {', '.join(b.checks['external_calls'])}")
    rules = ("alloc", "vla", "recursion", "loops", "globals", "reentrant", "float")
    out.append("  rules:     " + ", ".join(f"{r} {'ok' if b.checks[r] else 'FAIL'}" for r in rules)
               + f"; fits 1 MB flash {'yes' if b.checks['fits_flash'] else 'NO'}, 192 kB RAM {'yes' if b.checks['fits_ram'] else 'NO'}")
    out.extend(f"  VIOLATION {v}" for v in b.violations)
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", action="append", choices=sorted(ROBOTS), help="robot(s) (default: both)")
    p.add_argument("--real", action="append", choices=REALS, help="real type(s) (default: double and float)")
    p.add_argument("--build", type=Path, default=REPO / "build" / "firmware", help="build folder (default build/firmware)")
    p.add_argument("--json", type=Path, help="also write the full report as JSON")
    p.add_argument("--markdown", action="store_true", help="also print the summary as a Markdown table")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = p.parse_args(argv)
    if not have_toolchain():
        print(f"cross_compile: {tool('gcc')} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi, "
              "or run scripts/setup.sh as root)", file=sys.stderr)
        return 2
    builds = []
    try:
        for robot in args.robot or sorted(ROBOTS):
            for real in args.real or REALS:
                b = build(robot, real, args.build, args.jobs)
                print(text_report(b), flush=True)
                builds.append(b)
    except ToolError as exc:
        print(f"cross_compile: {exc}", file=sys.stderr)
        return 1
    if args.markdown:
        print(markdown(builds))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"compiler": _compiler_id(), "cflags": CFLAGS, "ldflags": LDFLAGS,
                                         "builds": [asdict(b) | {"ok": b.ok} for b in builds]}, indent=2, default=str) + "\n")
    ok = all(b.ok for b in builds)
    print(f"cross_compile: {'PASS' if ok else 'FAIL'} ({len(builds)} builds)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
