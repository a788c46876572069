"""Derive, emit, compile and time the combined tick function of each bundled robot.

    python benchmarks/derive_benchmark.py            # both robots, prints a Markdown table
    python benchmarks/derive_benchmark.py --runs 5   # the terms timing repeated, median of the runs

Per robot: derive + emit time, C size, operation counts (of the standalone d21 and mass_matrix
and of the combined terms), parts of the combined terms (emit.PART_OPS), compile time at -O2 of
the combined terms' file and of the whole folder (one compiler process per file, sequential:
one core), and the time of `<prefix>_terms` (benchmarks/terms_bench.c: the median over 20000
calls on varying states; with --runs, the median of the runs' medians). Compile times are CPU
seconds of the compiler (user + system, what one core spends; wall time on a loaded machine
is longer), with the wall time beside them.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from bundled import ROBOTS  # noqa: E402

from ifpc.derive.codegen import write_folder  # noqa: E402
from ifpc.derive.pipeline import derive  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402

CFLAGS = ["-std=c99", "-O2"]


def compile_seconds(cmds: list[list[str]]) -> tuple[float, float]:
    """(CPU seconds of the child processes, wall seconds) of running the commands one after the other."""
    before, t0 = os.times(), time.perf_counter()
    for cmd in cmds:
        subprocess.run(cmd, check=True)
    after = os.times()
    return (after.children_user - before.children_user) + (after.children_system - before.children_system), time.perf_counter() - t0


def bench(name: str, cfg: Path, tmp: Path, runs: int) -> dict:
    t0 = time.perf_counter()
    files = derive(cfg, out=tmp / name).files
    t_derive = time.perf_counter() - t0
    write_folder(files, tmp / name)
    folder = tmp / name
    inc = f"-I{folder / 'include'}"
    srcs = sorted((folder / "src").glob("*.c"))
    c_bytes = sum(p.stat().st_size for p in srcs)
    ops = Manifest.load(folder).ops()
    terms_c = folder / "src" / f"{name}_terms.c"
    parts = len(re.findall(rf"^int {name}_terms_part\d+\(.*\)$", terms_c.read_text(), re.M))
    obj = lambda src: ["cc", *CFLAGS, inc, "-c", str(src), "-o", str(tmp / f"{src.stem}.o")]  # noqa: E731
    terms_cpu, terms_wall = compile_seconds([obj(terms_c)])
    all_cpu, all_wall = compile_seconds([obj(src) for src in srcs])
    exe = tmp / f"bench_{name}"
    subprocess.run(["cc", *CFLAGS, inc, f"-DBENCH_HEADER=\"{name}.h\"", f"-DBENCH_PREFIX={name}",
                    f"-DBENCH_UPPER={name.upper()}", str(REPO / "benchmarks" / "terms_bench.c"), str(terms_c),
                    "-o", str(exe), "-lm"], check=True)
    outs = [subprocess.run([str(exe), "20000"], capture_output=True, text=True, check=True).stdout.strip() for _ in range(runs)]
    medians = [float(re.search(r"median ([0-9.]+) us", o)[1]) for o in outs]
    return {"name": name, "derive_s": t_derive, "c_kb": c_bytes / 1024, "ops": ops, "parts": parts,
            "terms_compile": (terms_cpu, terms_wall), "compile": (all_cpu, all_wall),
            "median_us": statistics.median(medians), "runs": medians, "tick": outs[len(outs) // 2]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of the terms timing (median of their medians)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(name, cfg, Path(tmp), args.runs) for name, cfg in sorted(ROBOTS.items())]
    print("| robot | derive + emit | C size | ops d21 / mass_matrix / terms | terms parts | "
          "compile -O2 terms.c (CPU, wall) | compile -O2 all files, 1 core (CPU, wall) | combined tick (median of runs) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        o, (tc, tw), (ac, aw) = r["ops"], r["terms_compile"], r["compile"]
        runs = ", ".join(f"{m:.3f}" for m in r["runs"])
        print(f"| {r['name']} | {r['derive_s']:.2f} s | {r['c_kb']:.0f} kB | {o['d21']} / {o['mass_matrix']} / {o['terms']} | "
              f"{r['parts']} | {tc:.1f} s, {tw:.1f} s | {ac:.1f} s, {aw:.1f} s | {r['median_us']:.3f} us (runs {runs}) |")
    for r in rows:
        print(f"{r['name']}: {r['tick']}")


if __name__ == "__main__":
    main()
