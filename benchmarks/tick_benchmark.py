"""Build and run benchmarks/tick_benchmark.c: the time of one IFPC tick, full (model terms included), the
control law alone (the tick with the terms evaluated beforehand) and the model terms alone.

    python benchmarks/tick_benchmark.py [--folder generated/talos_rf] [--cc gcc] [--opt -O2] [--ticks 10000]
                                        [--plain-metric] [--baseline DIR --rounds 5] [--callgrind]
                                        [--define IFPC_TORQUE=0] [--runtime DIR]

Compiles runtime/c/*.c, the folder's <prefix>_terms.c and the benchmark (cached by content in the ifpc
cache directory), runs it and prints its report: median, p99 and worst over the ticks. ifpc.c is
compiled with -D<f>=ifpc_bench_terms, the benchmark's hook (tick_benchmark.c), f being the generated function
that ifpc.h's IFPC_TERMS names with these flags (`terms_function`): <prefix>_terms, or <prefix>_terms_angle
in an angle-mode build (--define IFPC_TORQUE=0).

--baseline DIR builds a second runtime from DIR (a copy of runtime/c, e.g. `git show HEAD:runtime/c/...`)
against the same folder and benchmark, runs the two alternately (--rounds times each) and prints the
medians of each and their ratios (this machine's timings drift: only ratios measured in one run compare).
--callgrind counts instructions per tick under valgrind (full tick, control law alone, terms alone),
exact and repeatable where the timings are not.
Not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifpc import bundled  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402
from ifpc.runtime.build import cached, content_key, run  # noqa: E402

# glibc's memset clears a large block (the 15.7 kB terms struct of Talos) with `rep stosb`, which valgrind
# counts as one instruction per byte: 15.7k of the 41k it reported per talos_rf_terms call. With this
# tunable memset uses its vector-store loop for every size (one instruction per 32 bytes), so that the
# counts are the instructions the code executes, for Pinocchio and ifpc alike. Timings do not use it.
CALLGRIND_ENV = {"GLIBC_TUNABLES": "glibc.cpu.x86_rep_stosb_threshold=0x7fffffffffffffff"}


RUNTIME_C = ROOT / "runtime" / "c"
BENCH_C = ROOT / "benchmarks" / "tick_benchmark.c"


def terms_function(folder: Path, cc: str = "gcc", runtime: Path = RUNTIME_C, extra: tuple[str, ...] = ()) -> str:
    """The generated function that ifpc.h's IFPC_TERMS names for this folder and these -D flags (what the
    runtime calls each tick): the preprocessor's own answer."""
    name = Manifest.load(folder).robot.name
    probe = f'#include "ifpc.h"\nifpc_bench_terms_is IFPC_TERMS\n'
    res = subprocess.run([cc, "-std=c99", "-E", "-P", f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}",
                          *extra, f"-I{folder / 'include'}", f"-I{runtime}", "-x", "c", "-"],
                         input=probe, capture_output=True, text=True)
    m = re.search(r"^ifpc_bench_terms_is (\w+)\s*$", res.stdout, re.M)
    if res.returncode != 0 or m is None:
        raise SystemExit(f"cannot tell which function IFPC_TERMS names ({cc} -E exited {res.returncode}):\n{res.stderr}")
    return m[1]


def build(folder: Path, cc: str, opt: str, runtime: Path = RUNTIME_C, extra: tuple[str, ...] = ()) -> Path:
    name = Manifest.load(folder).robot.name
    terms = folder / "src" / f"{name}_terms.c"
    sources = [BENCH_C, *sorted(runtime.glob("*.c")), terms]
    headers = sorted(runtime.glob("*.h")) + [folder / "include" / f"{name}.h"]
    flags = ["-std=c99", *shlex.split(opt), "-Wall", "-Wextra", "-Werror", "-pedantic",
             f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}", *extra]
    key = content_key(sources + headers, compiler=cc, flags=flags)
    incs = [f"-I{folder / 'include'}", f"-I{runtime}"]

    def make(tmp: Path) -> None:
        fn = terms_function(folder, cc, runtime, extra)  # fixed by the key's files and flags: asked on a cache miss only
        objs = []
        for src in sources:
            obj = tmp / (src.stem + ".o")
            hook = [f"-D{fn}=ifpc_bench_terms"] if src.name == "ifpc.c" else []
            run([cc, *flags, *hook, *incs, "-c", str(src), "-o", str(obj)], src.name)
            objs.append(str(obj))
        run([cc, *objs, "-lm", "-o", str(tmp / "tick_benchmark")], "tick_benchmark")

    return cached(f"tick_benchmark-{name}-{key}", make) / "tick_benchmark"


def run_bench(exe: Path, ticks: int, plain: bool, mode: str = "both") -> tuple[str, dict[str, float]]:
    args = [str(exe), str(ticks)] + (["plain"] if plain else []) + [mode]
    res = subprocess.run(args, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{exe.name} failed ({res.returncode}):\n{res.stdout}{res.stderr}")
    m = re.search(r"RESULT full (\S+) law (\S+) terms (\S+)", res.stdout)
    values = dict(zip(("full", "law", "terms"), map(float, m.groups()))) if m else {}
    text = "\n".join(line for line in res.stdout.splitlines() if not line.startswith("RESULT"))
    return text, values


def callgrind(exe: Path, ticks: int, plain: bool, name: str, terms: str | None = None) -> dict[str, float]:
    """Instructions per tick (Ir): ifpc_tick inclusive in a full run and in a law-alone run, the terms per call
    (of the function `terms`, default `<name>_terms`: the one the build's IFPC_TERMS names, `terms_function`)."""
    if not shutil.which("valgrind"):
        raise SystemExit("--callgrind needs valgrind (apt-get install -y valgrind)")
    warm = 1000
    counts = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("full", "law"):
            out = Path(tmp) / f"cg.{mode}"
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                            str(exe), str(ticks)] + (["plain"] if plain else []) + [mode],
                           capture_output=True, text=True, check=True,
                           env={**os.environ, **CALLGRIND_ENV})
            ann = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(out)], capture_output=True,
                                 text=True, check=True).stdout
            per = {}
            for line in ann.splitlines():
                mm = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\S*:(\w+)\s", line)
                if mm:
                    per.setdefault(mm.group(2), int(mm.group(1).replace(",", "")))
            n_calls = warm + ticks
            counts[f"tick_{mode}"] = per.get(f"{name}_ifpc_tick", 0) / n_calls  # the runtime's symbols carry the prefix
            if mode == "full":
                # full run: terms inside the ticks (warm + ticks calls) and alone (ticks calls)
                counts["terms"] = per.get(terms or f"{name}_terms", 0) / (n_calls + ticks)
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="talos_rf", help="generated folder, or a bundled robot's name (default talos_rf)")
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--opt", default="-O2", help="optimisation flags, e.g. \"-O2 -march=native\"")
    ap.add_argument("--define", action="append", default=[], help="extra -D for every source, e.g. IFPC_TORQUE=0")
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--plain-metric", action="store_true", help="resolve redundancy in the joint-space metric (gains.inertia_weighted = 0)")
    ap.add_argument("--baseline", type=Path, help="a second runtime/c folder to compare against, run alternately")
    ap.add_argument("--runtime", type=Path, default=RUNTIME_C, help="the runtime's C sources to build (default runtime/c)")
    ap.add_argument("--rounds", type=int, default=5, help="runs of each build with --baseline")
    ap.add_argument("--callgrind", action="store_true", help="instructions per tick under valgrind's callgrind")
    args = ap.parse_args(argv)
    folder = bundled.generated_folder(args.folder).resolve()
    name = Manifest.load(folder).robot.name
    extra = tuple(f"-D{d}" for d in args.define)
    runtime = args.runtime.resolve()
    exe = build(folder, args.cc, args.opt, runtime, extra=extra)
    fn = terms_function(folder, args.cc, runtime, extra)
    print(f"{args.cc} {args.opt}{' ' + ' '.join(extra) if extra else ''}{' (plain metric)' if args.plain_metric else ''}"
          f"; model terms: {fn}")
    builds = {"current": exe}
    if args.baseline:
        builds["baseline"] = build(folder, args.cc, args.opt, args.baseline.resolve(), extra)
    if args.callgrind:
        cg = {label: callgrind(e, min(args.ticks, 2000), args.plain_metric, name, fn) for label, e in builds.items()}
        for label, c in cg.items():
            print(f"{label:9s} callgrind Ir/tick: full tick {c['tick_full']:9.0f}   control law alone {c['tick_law']:9.0f}"
                  f"   terms {c['terms']:9.0f}")
        if "baseline" in cg:
            b, c = cg["baseline"], cg["current"]
            print(f"ratio current/baseline: full tick {c['tick_full'] / b['tick_full']:.3f}   "
                  f"control law alone {c['tick_law'] / b['tick_law']:.3f}")
        return 0
    if not args.baseline:
        text, _ = run_bench(exe, args.ticks, args.plain_metric)
        print(text)
        return 0
    med: dict[str, dict[str, list[float]]] = {k: {"full": [], "law": [], "terms": []} for k in builds}
    for r in range(args.rounds):
        for label, e in (builds.items() if r % 2 == 0 else reversed(builds.items())):
            _, v = run_bench(e, args.ticks, args.plain_metric)
            for k in v:
                med[label][k].append(v[k])
    print(f"medians over {args.rounds} alternating runs of {args.ticks} ticks each (median of the per-run medians), us:")
    for label in builds:
        m = {k: statistics.median(v) for k, v in med[label].items()}
        print(f"  {label:9s} full tick {m['full']:7.3f}   control law alone {m['law']:7.3f}   terms alone {m['terms']:7.3f}"
              f"   full - terms {m['full'] - m['terms']:7.3f}")
    c = {k: statistics.median(v) for k, v in med["current"].items()}
    b = {k: statistics.median(v) for k, v in med["baseline"].items()}
    print(f"  ratio current/baseline: full tick {c['full'] / b['full']:.3f}   control law alone {c['law'] / b['law']:.3f}"
          f"   terms alone {c['terms'] / b['terms']:.3f} (same terms: about 1)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
