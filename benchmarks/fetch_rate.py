"""How fast this machine runs straight-line code, in bytes of machine code per ns, against the code's size;
and the generated terms' own rate beside it.

    python benchmarks/fetch_rate.py [--folder talos_rf] [--reps 2000]

The synthetic functions are N independent statements `a[k] = b[j] * c_k` (a load, a multiply by a constant
in memory, a store: no dependency between statements, so that only fetching and decoding the code can
limit them), for sizes from below the 32 kB L1 instruction cache to several times it. Each is compiled
with gcc -O2 and called `--reps` times; its lowest time is kept. The generated `<prefix>_terms` is timed
the same way (its size: the symbols of the function and its parts in the object file). A function far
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
TIMER = """#include <time.h>
static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
"""


def synthetic(n: int) -> str:
    """C of a straight-line function of n independent statements and a main timing it."""
    body = "\n".join(f"    a[{k}] = b[{(7 * k) % 2000}] * {1.0 + 1e-4 * k!r};" for k in range(n))
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
{TIMER}
void big(const double *b, double *a);
void big(const double *b, double *a)
{{
{body}
}}
int main(int argc, char **argv)
{{
    static double a[{n}], b[2000];
    int i, r, reps = argc > 1 ? atoi(argv[1]) : 2000;
    double best = 1e9;
    for (i = 0; i < 2000; ++i)
        b[i] = i;
    for (r = 0; r < reps; ++r) {{
        double t0 = now(), t1;
        big(b, a);
        t1 = now();
        if (t1 - t0 < best)
            best = t1 - t0;
    }}
    printf("best %.9f\\n", best);
    return a[1] == 0.5;
}}
"""


def terms_main(name: str) -> str:
    """A main timing `<name>_terms` at a fixed state (all joints at 0.1 rad, velocities 0.2 rad/s)."""
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"
{TIMER}
int main(int argc, char **argv)
{{
    static {name}_terms_t out;
    double theta[{name.upper()}_NJ], dtheta[{name.upper()}_NJ], best = 1e9;
    int i, r, reps = argc > 1 ? atoi(argv[1]) : 2000;
    for (i = 0; i < {name.upper()}_NJ; ++i) {{
        theta[i] = 0.1;
        dtheta[i] = 0.2;
    }}
    for (r = 0; r < reps; ++r) {{
        double t0 = now(), t1;
        {name}_terms(theta, dtheta, &out);
        t1 = now();
        if (t1 - t0 < best)
            best = t1 - t0;
    }}
    printf("best %.9f\\n", best);
    return out.com[0] != out.com[0];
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


def best_time(exe: Path, reps: int) -> float:
    res = subprocess.run([str(exe), str(reps)], capture_output=True, text=True)
    m = re.search(r"best (\S+)", res.stdout)
    if m is None:
        raise SystemExit(f"{exe.name} failed ({res.returncode}): {res.stderr}")
    return float(m[1])


def measure(folder: Path, reps: int) -> tuple[list[tuple[str, int, float]], tuple[str, int, float]]:
    """(label, bytes, seconds) of each synthetic function, and of the folder's terms."""
    name = Manifest.load(folder).robot.name
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in SIZES:
            src, obj, exe = tmp / f"s{n}.c", tmp / f"s{n}.o", tmp / f"s{n}"
            src.write_text(synthetic(n))
            run(["gcc", "-std=c99", "-O2", "-c", str(src), "-o", str(obj)], src.name)
            run(["gcc", str(obj), "-o", str(exe)], src.name)
            rows.append((f"synthetic, {n} statements", code_bytes(obj, "big"), best_time(exe, reps)))
        terms_c = folder / "src" / f"{name}_terms.c"
        main_c, t_obj, m_obj, exe = tmp / "main.c", tmp / "terms.o", tmp / "main.o", tmp / "terms"
        main_c.write_text(terms_main(name))
        inc = f"-I{folder / 'include'}"
        run(["gcc", "-std=c99", "-O2", inc, "-c", str(terms_c), "-o", str(t_obj)], terms_c.name)
        run(["gcc", "-std=c99", "-O2", inc, "-c", str(main_c), "-o", str(m_obj)], main_c.name)
        run(["gcc", str(m_obj), str(t_obj), "-lm", "-o", str(exe)], "terms")
        terms = (f"`{name}_terms`", code_bytes(t_obj, rf"{name}_terms(_part\d+)?"), best_time(exe, reps))
    return rows, terms


def markdown(rows, terms) -> str:
    lines = ["| code | machine code | lowest time per call | bytes per ns |", "|---|---|---|---|"]
    for label, size, t in [*rows, terms]:
        lines.append(f"| {label} | {size / 1024:.1f} kB | {t * 1e6:.3f} us | {size / (t * 1e9):.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="talos_rf", help="generated folder, or a bundled robot's name (default talos_rf)")
    ap.add_argument("--reps", type=int, default=2000)
    args = ap.parse_args(argv)
    rows, terms = measure(bundled.generated_folder(args.folder).resolve(), args.reps)
    print(markdown(rows, terms))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
