"""How fast this machine runs straight-line code, in bytes of machine code per ns, against the code's size;
and the generated terms' own rate beside it.

    python benchmarks/fetch_rate.py [--folder talos_rf] [--reps 2000] [--runs 5]

The synthetic functions are N independent statements `a[k] = b[j] * c_k` (a load, a multiply by one of 16
constants in memory, a store: no dependency between statements and little data, so that only fetching and decoding the code can
limit them), for sizes from below the 32 kB L1 instruction cache to several times it. Each is compiled
with gcc -O2 and called `--reps` times in each of `--runs` runs; the lowest of the runs' medians is kept. The generated `<prefix>_terms` is timed by
benchmarks/terms_bench.c (the median over as many calls, on varying states); its size: the symbols of the
function and its parts in the object file. A function far
larger than the instruction cache streams its code from L2 at every call: if the terms run at the rate of
the large synthetic functions, their time is set by their code's size, not by their operations.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifpc import bundled  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402
from ifpc.runtime.build import run  # noqa: E402

SIZES = (1000, 2000, 4000, 8000, 16000)   # statements of the synthetic functions (about 24 bytes each)
TERMS_BENCH = ROOT / "benchmarks" / "terms_bench.c"


def synthetic(n: int) -> str:
    """C of a straight-line function of n independent statements and a main printing the median of its calls
    in terms_bench.c's format."""
    body = "\n".join(f"    a[{k}] = b[{(7 * k) % 2000}] * {1.0 + 1e-4 * (k % 16)!r};" for k in range(n))
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void)
{{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}}
static int cmp(const void *x, const void *y)
{{
    const double u = *(const double *)x, v = *(const double *)y;
    return (u > v) - (u < v);
}}
void big(const double *b, double *a);
void big(const double *b, double *a)
{{
{body}
}}
int main(int argc, char **argv)
{{
    static double a[{n}], b[2000];
    int i, reps = argc > 1 ? atoi(argv[1]) : 2000;
    double *t = malloc(sizeof(double) * (size_t)reps);
    for (i = 0; i < 2000; ++i)
        b[i] = i;
    for (i = 0; i < reps; ++i) {{
        double t0 = now();
        big(b, a);
        t[i] = now() - t0;
    }}
    qsort(t, (size_t)reps, sizeof(double), cmp);
    printf("big: median %.3f us over %d calls (checksum %g)\\n", 1e6 * t[reps / 2], reps, a[1]);
    free(t);
    return 0;
}}
"""


def code_bytes(obj: Path, pattern: str) -> int:
    """Bytes of the text symbols of obj whose names match the regular expression."""
    res = subprocess.run(["nm", "-S", "--defined-only", str(obj)], capture_output=True, text=True, check=True)
    total = 0
    for line in res.stdout.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "Tt" and re.fullmatch(pattern, p[3]):
            total += int(p[1], 16)
    return total


def median_time(exe: Path, reps: int, runs: int) -> float:
    """The median time of one call, in seconds, from the "median X us" line of terms_bench.c's format: the
    lowest of `runs` runs (the least disturbed on a shared machine)."""
    best = float("inf")
    for _ in range(runs):
        res = subprocess.run([str(exe), str(reps)], capture_output=True, text=True)
        m = re.search(r"median ([0-9.]+) us", res.stdout)
        if res.returncode != 0 or m is None:
            raise SystemExit(f"{exe.name} failed ({res.returncode}): {res.stdout}{res.stderr}")
        best = min(best, 1e-6 * float(m[1]))
    return best


def measure(folder: Path, reps: int, runs: int = 5) -> tuple[list[tuple[str, int, float]], tuple[str, int, float]]:
    """(label, bytes, seconds) of each synthetic function, and of the folder's terms (timed by terms_bench.c)."""
    name = Manifest.load(folder).robot.name
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in SIZES:
            src, obj, exe = tmp / f"s{n}.c", tmp / f"s{n}.o", tmp / f"s{n}"
            src.write_text(synthetic(n))
            run(["gcc", "-std=c99", "-O2", "-c", str(src), "-o", str(obj)], src.name)
            run(["gcc", str(obj), "-o", str(exe)], src.name)
            rows.append((f"synthetic, {n} statements", code_bytes(obj, "big"), median_time(exe, reps, runs)))
        terms_c = folder / "src" / f"{name}_terms.c"
        t_obj, exe = tmp / "terms.o", tmp / "terms"
        inc = f"-I{folder / 'include'}"
        run(["gcc", "-std=c99", "-O2", inc, "-c", str(terms_c), "-o", str(t_obj)], terms_c.name)
        run(["gcc", "-std=c99", "-O2", inc, f"-DBENCH_HEADER=\"{name}.h\"", f"-DBENCH_PREFIX={name}",
             f"-DBENCH_UPPER={name.upper()}", str(TERMS_BENCH), str(t_obj), "-lm", "-o", str(exe)], TERMS_BENCH.name)
        terms = (f"`{name}_terms`", code_bytes(t_obj, rf"{name}_terms(_part\d+)?"), median_time(exe, reps, runs))
    return rows, terms


def markdown(rows, terms) -> str:
    lines = ["| code | machine code | median time per call | bytes per ns |", "|---|---|---|---|"]
    for label, size, t in [*rows, terms]:
        lines.append(f"| {label} | {size / 1024:.1f} kB | {t * 1e6:.3f} us | {size / (t * 1e9):.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="talos_rf", help="generated folder, or a bundled robot's name (default talos_rf)")
    ap.add_argument("--reps", type=int, default=2000, help="calls per run (default 2000)")
    ap.add_argument("--runs", type=int, default=5, help="runs of each program; the lowest median is kept (default 5)")
    args = ap.parse_args(argv)
    rows, terms = measure(bundled.generated_folder(args.folder).resolve(), args.reps, args.runs)
    print(markdown(rows, terms))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
