"""The cross-compilation report: a text block per build, a Markdown table (docs/benchmarks.md), JSON."""

from __future__ import annotations

import json
from dataclasses import asdict

from .image import Build
from .toolchain import CFLAGS, LDFLAGS, gcc_id
from .violations import Rule


def kb(n: int) -> str:
    return f"{n / 1024:.1f} kB"


def _fits(b: Build) -> tuple[str, str]:
    return ("yes" if b.checks["fits_flash"] else "NO"), ("yes" if b.checks["fits_ram"] else "NO")


def markdown(builds: list[Build]) -> str:
    lines = ["| robot | real | generated .text / .data / .bss | runtime .text / .data / .bss | image flash | image RAM (.data + .bss) | worst stack | fits 1 MB / 192 kB |",
             "|---|---|---|---|---|---|---|---|"]
    for b in builds:
        g, r, img = b.generated, b.runtime_size, b.image
        lines.append(f"| {b.robot} | {b.real} | {g['text']} / {g['data']} / {g['bss']} | {r['text']} / {r['data']} / {r['bss']} "
                     f"| {img['flash']} ({kb(img['flash'])}) | {img['ram_static']} ({kb(img['ram_static'])}) "
                     f"| {b.stack['worst']} B (ifpc_tick) | {' / '.join(_fits(b))} |")
    return "\n".join(lines)


def text_report(b: Build) -> str:
    g, r, img = b.generated, b.runtime_size, b.image
    out = [f"{b.robot} ({b.real}): {b.folder}",
           f"  generated: {g['objects']} objects, text {g['text']}, data {g['data']}, bss {g['bss']}"
           f"  ({b.robot}_terms.o alone: text {b.terms_object['text']})",
           f"  runtime:   text {r['text']}, data {r['data']}, bss {r['bss']}",
           f"  image:     flash {img['flash']} ({kb(img['flash'])}), RAM .data+.bss {img['ram_static']} "
           f"({kb(img['ram_static'])}), + worst stack {b.stack['worst']} = {img['ram_total']} ({kb(img['ram_total'])})",
           "  structs:   " + ", ".join(f"{k} {v}" for k, v in b.structs.items()),
           f"  stack:     largest generated frame {b.stack['max_frame_generated']} B"]
    est = b.stack["estimator"]
    out.append(f"             (disassembly estimate = -fstack-usage on {est['equal']} of {est['compared']} of our functions"
               f"{', under on ' + ', '.join(est['under']) if est['under'] else ''})")
    for e, s in b.stack.items():
        if isinstance(s, dict) and "own" in s:
            out.append(f"             {e}: {s['own']} B in our code, {s['with_library']} B with library calls ({' > '.join(s['path'])})")
    out.append(f"  loops:     {b.loops}")
    out.append(f"  external calls: {', '.join(b.checks['external_calls'])}")
    flash, ram = _fits(b)
    out.append("  rules:     " + ", ".join(f"{r} {'ok' if b.checks[r] else 'FAIL'}" for r in Rule)
               + f"; fits 1 MB flash {flash}, 192 kB RAM {ram}")
    out.extend(f"  VIOLATION {v}" for v in b.violations)
    return "\n".join(out)


def json_report(builds: list[Build]) -> str:
    """The compiler, the flags and every build (violations as {rule, where, detail})."""
    return json.dumps({"compiler": gcc_id(), "cflags": CFLAGS, "ldflags": LDFLAGS,
                       "builds": [asdict(b) | {"ok": b.ok} for b in builds]}, indent=2, default=str) + "\n"
