"""Where the control law's time goes: upper bounds by removal. Each bound is the law-alone median of the
tick with one part taken out, timed against the unmodified tick in the same run.

    python benchmarks/law_bounds.py [--folder talos_rf] [--rounds 5] [--ticks 10000] [--write]

(--write: into the law-bounds section of docs/benchmarks.md.)

A bound builds a copy of runtime/c with a few exact text edits (`BOUNDS`; an edit that no longer applies
stops the script: the bound would measure something else) and, for the metric, the tick's own plain-metric
gain. The builds are benchmarks/tick_benchmark.c's angle-mode one (-DIFPC_TORQUE=0, the build of the
issue-12 tick target), every tick the control law alone. Every run must end with no error status and no
damped tick: a removal that broke the tick, or changed its path, would time something else. The runs
alternate between the builds; each keeps the lowest of its runs' medians (the least disturbed run on a
shared machine). "Saved" is the baseline's median minus the bound's: what the part costs at most.

Callgrind counts instructions (benchmarks/tick_benchmark.py --callgrind, docs/benchmarks.md); these are
times, which on a core that retires several instructions per cycle follow the serial chains (divisions,
triangular solves, the estimator's iterations) more than the instruction count.
"""

from __future__ import annotations

import argparse
import datetime
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from ifpc import bundled  # noqa: E402
from tick_benchmark import RUNTIME_C, build, run_bench  # noqa: E402

ANGLE = ("-DIFPC_TORQUE=0",)
DOC = ROOT / "docs" / "benchmarks.md"
BEGIN, END = "<!-- law-bounds:begin -->", "<!-- law-bounds:end -->"


@dataclass(frozen=True)
class Edit:
    """Replace `old` (exactly once) by `new` in runtime/c/`file`."""

    file: str
    old: str
    new: str


@dataclass(frozen=True)
class Bound:
    name: str
    what: str
    edits: tuple[Edit, ...] = ()
    plain: bool = False   # the tick's plain metric (gains.inertia_weighted = 0)


CHECKS = (
    Edit("ifpc.c", "        return IFPC_NOT_READY;\n    if (!gains_ok(g)",
         "        return IFPC_NOT_READY;\n    if (theta)\n        return IFPC_OK;\n    if (!gains_ok(g)"),
    Edit("ifpc.c", "    if (!all_finite(NJ, out->ddtheta_ref) ||",
         "    if (tk->dt < IFPC_C(0.0) && (!all_finite(NJ, out->ddtheta_ref) ||"),
    Edit("ifpc.c", "!all_finite(NT, out->wrench_pred))", "!all_finite(NT, out->wrench_pred)))"),
)
# after the batched first solves (the uniform vector and Higham's), no iteration: an estimate of the same order
ESTIMATES = (
    Edit("ifpc_linalg.c", "    ifpc_real est = IFPC_C(0.0), alt;\n",
         "    ifpc_real est = IFPC_C(0.0), alt;\n    if (v)\n        return sum_abs(n, x) + sum_abs(n, v);\n"),
)
REDUNDANT = (
    Edit("ifpc.c", "    group_targets(g, ref, theta, dtheta, order, n, dd0, sc);\n    /* task rows",
         "    group_targets(g, ref, theta, dtheta, order, n, dd0, sc);\n"
         "    if (n > 0) {\n        for (k = 0; k < n; ++k)\n            tk->dd[order[k]] = dd0[k];\n"
         "        return IFPC_OK;\n    }\n    /* task rows"),
)

BOUNDS = (
    Bound("checks", "the input, gains and output checks (finiteness, rigid poses, ranges, joint limits)", CHECKS),
    Bound("estimates", "the condition estimates' iterations (Hager-Higham), past their batched first solves",
          ESTIMATES),
    Bound("metric", "the inertia metric of the redundant groups (their plain metric instead)", plain=True),
    Bound("all three", "the checks, the estimates' iterations and the inertia metric together",
          CHECKS + ESTIMATES, plain=True),
    Bound("redundant groups", "the redundant groups' solves (Talos' arms: tasks, metric, K, Gram solve; "
          "their null-space targets kept)", REDUNDANT),
)


def edited_runtime(edits: tuple[Edit, ...], into: Path) -> Path:
    """A copy of runtime/c with the edits applied (each exactly once), in `into`."""
    dst = into / "c"
    shutil.copytree(RUNTIME_C, dst)
    for e in edits:
        path = dst / e.file
        text = path.read_text()
        if text.count(e.old) != 1:
            raise SystemExit(f"law_bounds: the edit of runtime/c/{e.file} no longer applies "
                             f"(found {text.count(e.old)} times): {e.old.strip()[:70]!r}")
        path.write_text(text.replace(e.old, e.new))
    return dst


def law_median(exe: Path, ticks: int, plain: bool) -> float:
    """The law-alone median of one run (tick_benchmark's "law" mode), in us; the run must have no error and
    no damped tick."""
    text, _ = run_bench(exe, ticks, plain, "law")
    med = re.search(r"control law alone\s+median\s+(\S+) us", text)
    st = re.search(r"statuses: ok (\d+), damped (\d+), errors (\d+)", text)
    if not med or not st:
        raise SystemExit(f"law_bounds: {exe} printed no law-alone median or statuses:\n{text}")
    if int(st[2]) or int(st[3]):
        raise SystemExit(f"law_bounds: {exe.parent.name}: {st[0]}: the edited tick takes another path")
    return float(med[1])


def run(folder: Path, rounds: int, ticks: int) -> tuple[float, list[tuple[Bound, float]]]:
    """The baseline's law-alone time and each bound's, in us (the lowest of `rounds` alternating runs)."""
    with tempfile.TemporaryDirectory() as tmp:
        exes = {"baseline": (build(folder, "gcc", "-O2", RUNTIME_C, ANGLE), False)}
        for i, b in enumerate(BOUNDS):
            rt = edited_runtime(b.edits, Path(tmp) / str(i)) if b.edits else RUNTIME_C
            exes[b.name] = (build(folder, "gcc", "-O2", rt, ANGLE), b.plain)
        best = {k: float("inf") for k in exes}
        for r in range(rounds):
            for k in (list(exes) if r % 2 == 0 else list(reversed(exes))):
                exe, plain = exes[k]
                best[k] = min(best[k], law_median(exe, ticks, plain))
    return best["baseline"], [(b, best[b.name]) for b in BOUNDS]


def markdown(name: str, base: float, bounds: list[tuple[Bound, float]], rounds: int, ticks: int) -> str:
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    lines = [f"Generated by `python benchmarks/law_bounds.py --rounds {rounds} --ticks {ticks} --write` on "
             f"{datetime.date.today().isoformat()} ({gcc}). {name}, angle-mode build (-DIFPC_TORQUE=0), -O2: "
             f"the control law alone {base:.2f} us (each build: the lowest median of {rounds} alternating runs "
             f"of {ticks} ticks).", "",
             "| removed from the control law | law alone without it | saved at most | share of the law |",
             "|---|---|---|---|"]
    for b, t in bounds:
        lines.append(f"| {b.what} | {t:.2f} us | {base - t:.2f} us | {100 * (base - t) / base:.0f} % |")
    return "\n".join(lines)


def write(table: str, doc: Path = DOC) -> None:
    import pinbench  # Pinocchio's import, only to write
    pinbench.write_section(doc, BEGIN, END, "Where the control law's time goes (issue 12)", table)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="talos_rf", help="generated folder, or a bundled robot's name (default talos_rf)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--write", action="store_true", help=f"replace the law-bounds section of {DOC.name}")
    args = ap.parse_args(argv)
    folder = bundled.generated_folder(args.folder).resolve()
    base, bounds = run(folder, args.rounds, args.ticks)
    table = markdown(folder.name, base, bounds, args.rounds, args.ticks)
    print(table)
    if args.write:
        write(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
