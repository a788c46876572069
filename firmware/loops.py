"""The loop rule: generated code has no loop at all; every runtime loop is a counted `for` with a
bound that is a compile-time constant or not written in the loop (clang's JSON AST). The AST walk
also gives the runtime's source-level call graph, before inlining."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from ifpc.runtime.build import run

from .violations import Rule, Violation

_LOOP_WORDS = re.compile(r"\b(for|while|do|goto)\b")


def strip_comments(text: str) -> str:
    """C text without comments, string literals emptied."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r'"(\\.|[^"\\])*"', '""', text)


def generated_loops(src: Path) -> list[Violation]:
    """A violation per loop keyword in a generated source (there must be none: straight-line code)."""
    text = strip_comments(src.read_text())
    return [Violation(Rule.LOOPS, src.name, f"'{m.group(1)}': generated code must be straight-line")
            for m in _LOOP_WORDS.finditer(text)]


# -- clang AST ------------------------------------------------------------------------------------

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
        if k == "BinaryOperator" and n.get("opcode") == "=":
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
            if decl.get("kind") == "EnumConstantDecl":
                continue
            idents.append(decl["id"])
        elif n.get("kind") == "MemberExpr":
            idents.append("." + n.get("name", ""))
        elif n.get("kind") == "CallExpr":
            return None
    if not idents:
        return "constant"
    return None if any(_written(body, i) for i in idents) else "invariant"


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


def _check_for(n) -> tuple[str | None, str]:
    """(bound kind, "") of a counted for loop, or (None, why it is not one)."""
    _, _, cond, inc, body = (list(n.get("inner", [])) + [{}] * 5)[:5]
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


@dataclass
class SourceLoops:
    """The loops of one runtime source: counts by bound kind, the violations (loops, and calls
    through a pointer under the recursion rule), and its source-level call graph."""

    counts: dict[str, int]             # "constant", "invariant"
    violations: list[Violation]
    calls: dict[str, list[str]]


def have_clang() -> bool:
    return shutil.which("clang") is not None


def runtime_loops(src: Path, include_dirs: list[Path], defines: list[str]) -> SourceLoops:
    """Every loop and call of a runtime source, from clang's AST (needs clang: see have_clang)."""
    cmd = ["clang", "-std=c99", "-fsyntax-only", "-Xclang", "-ast-dump=json", *defines,
           *[f"-I{d}" for d in include_dirs], str(src)]
    ast = json.loads(run(cmd, f"clang AST of {src.name}"))
    counts = {"constant": 0, "invariant": 0}
    bad: list[Violation] = []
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
                    bad.append(Violation(Rule.RECURSION, f"{src.name}:{fn.get('name')}", "call through a function pointer"))
            line = n.get("range", {}).get("begin", {}).get("line") or n.get("loc", {}).get("line")
            where = f"{src.name}:{fn.get('name')}" + (f":{line}" if line else "")
            if k == "ForStmt":
                kind, why = _check_for(n)
                if kind:
                    counts[kind] += 1
                else:
                    bad.append(Violation(Rule.LOOPS, where, f"for loop: {why}"))
            elif k in ("WhileStmt", "DoStmt", "GotoStmt", "IndirectGotoStmt"):
                bad.append(Violation(Rule.LOOPS, where, f"{k} (use a counted for loop)"))
    return SourceLoops(counts, bad, {f: sorted(set(c)) for f, c in calls.items()})
