"""Derive, emit, compile and time the combined tick function of each bundled robot.

    python benchmarks/derive_benchmark.py            # both robots, prints a Markdown table
"""

from __future__ import annotations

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


def bench(name: str, cfg: Path, tmp: Path) -> dict:
    t0 = time.perf_counter()
    files = derive(cfg, out=tmp / name).files
    t_derive = time.perf_counter() - t0
    write_folder(files, tmp / name)
    folder = tmp / name
    srcs = sorted((folder / "src").glob("*.c"))
    c_bytes = sum(p.stat().st_size for p in srcs)
    ops = Manifest.load(folder).ops()
    # Compile time at -O2, all sources, one compiler process per file, sequential (the worst case).
    t0 = time.perf_counter()
    for src in srcs:
        subprocess.run(["cc", "-std=c99", "-O2", f"-I{folder / 'include'}", "-c", str(src), "-o", str(tmp / f"{src.stem}.o")], check=True)
    t_compile = time.perf_counter() - t0
    upper = name.upper()
    exe = tmp / f"bench_{name}"
    subprocess.run(["cc", "-std=c99", "-O2", f"-I{folder / 'include'}", f"-DBENCH_HEADER=\"{name}.h\"",
                    f"-DBENCH_PREFIX={name}", f"-DBENCH_UPPER={upper}", str(REPO / "benchmarks" / "terms_bench.c"),
                    str(folder / "src" / f"{name}_terms.c"), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe), "20000"], capture_output=True, text=True, check=True).stdout.strip()
    return {"name": name, "derive_s": t_derive, "c_kb": c_bytes / 1024, "ops": ops, "compile_s": t_compile, "tick": out}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(name, cfg, Path(tmp)) for name, cfg in sorted(ROBOTS.items())]
    print("| robot | derive + emit | C size | ops d21 / mass_matrix / terms | compile -O2 (all files, 1 core) | combined tick |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        o = r["ops"]
        print(f"| {r['name']} | {r['derive_s']:.2f} s | {r['c_kb']:.0f} kB | {o['d21']} / {o['mass_matrix']} / {o['terms']} | "
              f"{r['compile_s']:.1f} s | {r['tick']} |")


if __name__ == "__main__":
    main()
