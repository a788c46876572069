"""Build and run benchmarks/tick_benchmark.c: the time of one full IFPC tick (model terms included).

    python benchmarks/tick_benchmark.py [--folder generated/talos_rf] [--cc gcc] [--opt -O2] [--ticks 10000]

Compiles runtime/c/*.c, the folder's <prefix>_terms.c and the benchmark (cached by content in
the ifpc cache directory), runs it and prints its report: median, p99 and worst over the ticks.
Not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifpc import bundled  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402
from ifpc.runtime.build import cached, content_key, run  # noqa: E402

RUNTIME_C = ROOT / "runtime" / "c"


def build(folder: Path, cc: str, opt: str) -> Path:
    name = Manifest.load(folder).robot.name
    sources = [ROOT / "benchmarks" / "tick_benchmark.c", *sorted(RUNTIME_C.glob("*.c")), folder / "src" / f"{name}_terms.c"]
    headers = sorted(RUNTIME_C.glob("*.h")) + [folder / "include" / f"{name}.h"]
    flags = ["-std=c99", *shlex.split(opt), "-Wall", "-Wextra", "-Werror", "-pedantic",
             f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}"]
    key = content_key(sources + headers, compiler=cc, flags=flags)
    incs = [f"-I{folder / 'include'}", f"-I{RUNTIME_C}"]
    entry = cached(f"tick_benchmark-{name}-{key}",
                   lambda tmp: run([cc, *flags, *incs, *map(str, sources), "-lm", "-o", str(tmp / "tick_benchmark")],
                                   "tick_benchmark.c"))
    return entry / "tick_benchmark"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="talos_rf", help="generated folder, or a bundled robot's name (default talos_rf)")
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--opt", default="-O2", help="optimisation flags, e.g. \"-O2 -march=native\"")
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--plain-metric", action="store_true", help="resolve redundancy in the joint-space metric (gains.inertia_weighted = 0)")
    args = ap.parse_args(argv)
    exe = build(bundled.generated_folder(args.folder).resolve(), args.cc, args.opt)
    print(f"{args.cc} {args.opt}{' (plain metric)' if args.plain_metric else ''}")
    return subprocess.run([str(exe), str(args.ticks)] + (["plain"] if args.plain_metric else [])).returncode


if __name__ == "__main__":
    sys.exit(main())
