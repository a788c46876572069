"""Stack use and call graphs: -fstack-usage (.su) and -fcallgraph-info (.ci) of our objects, frame
estimates from the disassembly for library code, cycles, and the worst call chain from an entry."""

from __future__ import annotations

import re
from pathlib import Path

from ifpc.runtime.build import BuildError, run

from .toolchain import tool

INDIRECT = "__indirect_call"   # -fcallgraph-info's callee for a call through a pointer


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
    """Largest sum of frames over the call paths from entry (graph must be acyclic from entry); of
    equal sums, the path through the callee first in name order."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, depth: int) -> tuple[int, list[str]]:
        if f in memo:
            return memo[f]
        if depth > 200:
            raise BuildError(f"call chain from {entry} deeper than 200 (a cycle?)")
        best = (0, [])
        for g in sorted(graph.get(f, ())):
            s, p = visit(g, depth + 1)
            if s > best[0]:
                best = (s, p)
        memo[f] = (frames.get(f, 0) + best[0], [f] + best[1])
        return memo[f]

    return visit(entry, 0)


def stack_report(elf: Path, su: dict[str, tuple[int, str]], graph: dict[str, set[str]], defined: set[str],
                 entries: dict[str, str], generated) -> dict:
    """Worst stack from each entry of a linked image: -fstack-usage frames for our functions (graph
    and defined: our objects' call graph and functions), disassembly estimates for the library's.
    entries: {report key: entry function}; generated: the functions of the generated objects.

    Keys: max_frame_generated (largest frame of a generated function); per entry {own, own_path,
    with_library, path}; library_cycle (if the library's call graph has one); estimator (the
    disassembly estimate against -fstack-usage on our functions: compared, equal, under)."""
    lib_frames, lib_calls = image_frames(elf)
    frames = dict(lib_frames)
    full_graph = {k: set(v) for k, v in lib_calls.items()}
    for fn, (size, _) in su.items():
        frames[fn] = size
    for a, cs in graph.items():
        full_graph[a] = {c for c in cs if not c.startswith(INDIRECT)}
    compared = [(f, su[f][0], lib_frames[f]) for f in su if f in lib_frames]
    generated = set(generated)
    out: dict = {"max_frame_generated": max(s for f, (s, _) in su.items() if f in generated)}
    own_frames = {f: s for f, (s, _) in su.items()}
    for key, e in entries.items():
        own, own_path = worst_stack(e, own_frames, graph)
        tot, path = worst_stack(e, frames, full_graph)
        out[key] = {"own": own, "own_path": own_path, "with_library": tot, "path": path}
    lib_cycle = find_cycle(full_graph, set(full_graph) - defined)
    if lib_cycle:
        out["library_cycle"] = lib_cycle
    out["estimator"] = {"compared": len(compared), "equal": sum(1 for _, a, e in compared if a == e),
                        "under": [f for f, a, e in compared if e < a]}
    return out
