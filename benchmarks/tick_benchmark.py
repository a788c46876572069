"""Build and run benchmarks/tick_benchmark.c: the time of one full IFPC tick (model terms included).

    python benchmarks/tick_benchmark.py [--folder generated/talos_rf] [--cc gcc] [--opt -O2] [--ticks 10000]

Compiles runtime/c/*.c, the folder's <prefix>_terms.c and the benchmark (cached by content in
the ifpc cache directory), runs it and prints its report: median, p99 and worst over the ticks.
Not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifpc.runtime.load import cache_dir  # noqa: E402


def build(folder: Path, cc: str, opt: str) -> Path:
    name = json.loads((folder / "MANIFEST.json").read_text())["robot"]["name"]
    runtime = sorted((ROOT / "runtime" / "c").glob("*.c"))
    sources = [ROOT / "benchmarks" / "tick_benchmark.c", *runtime, folder / "src" / f"{name}_terms.c"]
    headers = sorted((ROOT / "runtime" / "c").glob("*.h")) + [folder / "include" / f"{name}.h"]
    flags = ["-std=c99", *shlex.split(opt), "-Wall", "-Wextra", "-Werror", "-pedantic",
             f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}"]
    h = hashlib.sha256(" ".join([cc, *flags]).encode())
    for p in sources + headers:
        h.update(p.read_bytes())
    exe = cache_dir() / f"tick_benchmark-{name}-{h.hexdigest()[:16]}"
    if not exe.is_file():
        exe.parent.mkdir(parents=True, exist_ok=True)
        cmd = [cc, *flags, f"-I{folder / 'include'}", f"-I{ROOT / 'runtime' / 'c'}", *map(str, sources), "-lm",
               "-o", str(exe)]
        subprocess.run(cmd, check=True)
    return exe


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default=str(ROOT / "generated" / "talos_rf"))
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--opt", default="-O2", help="optimisation flags, e.g. \"-O2 -march=native\"")
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--plain-metric", action="store_true", help="resolve redundancy in the joint-space metric (gains.inertia_weighted = 0)")
    args = ap.parse_args(argv)
    exe = build(Path(args.folder).resolve(), args.cc, args.opt)
    print(f"{args.cc} {args.opt}{' (plain metric)' if args.plain_metric else ''}")
    return subprocess.run([str(exe), str(args.ticks)] + (["plain"] if args.plain_metric else [])).returncode


if __name__ == "__main__":
    sys.exit(main())
