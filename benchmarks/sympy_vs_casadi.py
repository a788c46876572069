"""SymPy (Euler-Lagrange) vs CasADi (spatial recursions) on the planar models: derive time, ops per term, tick.

    python benchmarks/sympy_vs_casadi.py            # prints the Markdown of docs/benchmarks.md's section

Each backend derives and emits the model into a temporary folder; `<prefix>_terms` is then
timed with benchmarks/terms_bench.c (-O2, 20000 calls).
"""

from __future__ import annotations

import re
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

MODELS = {
    "hrp2_sagittal": ROBOTS["hrp2_sagittal"],
    "planar_4link": REPO / "tests" / "data" / "planar_4link.toml",
}
BACKENDS = ("casadi", "sympy")


def run(name: str, cfg: Path, backend: str, tmp: Path) -> dict:
    t0 = time.perf_counter()
    res = derive(cfg, out=tmp / f"{name}_{backend}", backend=backend)
    t_derive = time.perf_counter() - t0
    write_folder(res.files, res.dest)
    folder = res.dest
    ops = Manifest.load(folder).ops()
    c_kb = sum(p.stat().st_size for p in (folder / "src").glob("*.c")) / 1024
    exe = tmp / f"bench_{name}_{backend}"
    subprocess.run(["cc", "-std=c99", "-O2", f"-I{folder / 'include'}", f"-DBENCH_HEADER=\"{name}.h\"",
                    f"-DBENCH_PREFIX={name}", f"-DBENCH_UPPER={name.upper()}", str(REPO / "benchmarks" / "terms_bench.c"),
                    str(folder / "src" / f"{name}_terms.c"), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe), "20000"], capture_output=True, text=True, check=True).stdout
    median = float(re.search(r"median ([0-9.]+) us", out).group(1))
    return {"derive_s": t_derive, "ops": ops, "c_kb": c_kb, "tick_us": median}


def main() -> None:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, cfg in MODELS.items():
            for backend in BACKENDS:
                results[name, backend] = run(name, cfg, backend, Path(tmp))
    print("| model | backend | derive + emit | C size | `<prefix>_terms` tick (median) |")
    print("|---|---|---|---|---|")
    for (name, backend), r in results.items():
        print(f"| {name} | {backend} | {r['derive_s']:.1f} s | {r['c_kb']:.0f} kB | {r['tick_us']:.2f} us |")
    print()
    for name in MODELS:
        fns = list(results[name, "casadi"]["ops"])
        print(f"Operations per function, {name} (CasADi / SymPy):")
        print()
        print("| " + " | ".join(["backend"] + fns) + " |")
        print("|" + "---|" * (len(fns) + 1))
        for backend in BACKENDS:
            print("| " + " | ".join([backend] + [str(results[name, backend]["ops"][f]) for f in fns]) + " |")
        print()


if __name__ == "__main__":
    main()
