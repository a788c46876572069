"""Pinocchio (C++) against the generated code, side by side: the table of docs/benchmarks.md (issue 12).

    python benchmarks/speed_table.py [--reps 20000] [--robots talos_rf hrp2_sagittal] [--write]

For each robot, in one run and with the same number of calls each:
  (a) Pinocchio computing every term of `<prefix>_terms` (benchmarks/pinocchio_terms.cpp),
  (b) the generated `<prefix>_terms`, linked into the same program and timed interleaved with (a),
  (c) the full controller tick `ifpc_tick` (benchmarks/tick_benchmark.c, as tick_benchmark.py builds it),
  (d) Pinocchio without the torque terms D11, vC1, g1 (what angle mode needs), beside the generated
      `<prefix>_terms_angle` (the fields an angle-mode tick reads),
  (e) the angle-mode tick: `ifpc_tick` of the runtime built with -DIFPC_TORQUE=0 (its model terms are
      `<prefix>_terms_angle`), against Pinocchio's angle-mode terms (d) alone.
The program first checks on 64 random states that (a) equals (b) to 1e-9 (relative, per field),
and fails otherwise. Medians of per-call times (clock_gettime); beside them the instructions per
call counted by callgrind (--callgrind-calls calls; stable on a loaded machine). Prints a Markdown
table; --write puts it between the speed-table markers of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pinbench  # noqa: E402  (first: it imports the installed ifpc before tick_benchmark touches sys.path)
import tick_benchmark  # noqa: E402

from ifpc import bundled  # noqa: E402

DOC = pinbench.ROOT / "docs" / "benchmarks.md"
BEGIN, END = "<!-- speed-table:begin -->", "<!-- speed-table:end -->"


@dataclass
class Row:
    robot: str
    key: str      # what the row measures: one of the keys of TARGETS' rows, or another short name
    figure: str
    pin_us: float | None
    ifpc_us: float
    pin_ir: float | None = None
    ifpc_ir: float | None = None


@dataclass
class Result:
    rows: list[Row] = field(default_factory=list)
    checks: dict[str, float] = field(default_factory=dict)   # robot -> worst relative difference
    reps: int = 0
    calls: int = 0
    rounds: int = 1


# tick_benchmark's modes and the line each prints its median on
_TICK_MODES = {"full": r"ifpc_tick \(full\)", "law": r"control law alone"}


def tick(folder: Path, reps: int, rounds: int, defines: tuple[str, ...] = (),
         runtime: Path = tick_benchmark.RUNTIME_C, mode: str = "full") -> tuple[Path, float, int]:
    """(tick_benchmark executable, median in us (lowest of `rounds` runs), warm-up ticks) of every tick
    full (mode "full": ifpc_tick) or of the control law alone (mode "law": the tick with its model terms
    evaluated beforehand). defines: extra -D flags of the build (("IFPC_TORQUE=0",): angle mode);
    runtime: the folder of the runtime's sources (default runtime/c)."""
    exe = tick_benchmark.build(folder, "gcc", "-O2", runtime, extra=tuple(f"-D{d}" for d in defines))
    best = math.inf
    for _ in range(rounds):
        out = subprocess.run([str(exe), str(reps), mode], capture_output=True, text=True)
        m = re.search(_TICK_MODES[mode] + r"\s+median\s+(\S+) us", out.stdout)
        warm = re.search(r"\(\+(\d+) warm-up\)", out.stdout)
        if out.returncode != 0 or m is None or warm is None:
            raise RuntimeError(f"{exe} exited {out.returncode}:\n{out.stdout}{out.stderr}")
        best = min(best, float(m[1]))
    return exe, best, int(warm[1])


def generated_folder(robot: str) -> Path:
    """The checkout's generated/<robot> (what the other benchmarks time), else the bundled one."""
    folder = pinbench.ROOT / "generated" / robot
    return folder if (folder / "MANIFEST.json").is_file() else bundled.generated_folder(robot).resolve()


def measure(robot: str, reps: int, calls: int, rounds: int, tmp: Path, result: Result,
            runtime: Path = tick_benchmark.RUNTIME_C) -> None:
    folder = generated_folder(robot)
    inputs = pinbench.export(folder, tmp / robot)
    exe = pinbench.executable(folder)
    result.checks[robot], _ = pinbench.check(exe, inputs)
    t = pinbench.time_kernels(exe, inputs, reps, rounds=rounds)
    tick_exe, tick_us, warm = tick(folder, reps, rounds, runtime=runtime)
    angle_exe, angle_us, angle_warm = tick(folder, reps, rounds, ("IFPC_TORQUE=0",), runtime)
    _, law_us, _ = tick(folder, reps, rounds, ("IFPC_TORQUE=0",), runtime, mode="law")
    ir = {}
    if calls:
        args = [exe, *inputs.args(), "count"]
        ir["full"] = pinbench.callgrind([*args, "full", calls], "bench_pinocchio_terms", calls)
        ir["angle"] = pinbench.callgrind([*args, "angle", calls], "bench_pinocchio_angle", calls)
        ir["ifpc"] = pinbench.callgrind([*args, "ifpc", calls], "bench_ifpc_terms", calls)
        ir["ifpc_angle"] = pinbench.callgrind([*args, "ifpc_angle", calls], "bench_ifpc_angle", calls)
        ir["tick"] = pinbench.callgrind([tick_exe, calls, "full"], f"{robot}_ifpc_tick", calls + warm)  # prefixed runtime symbols
        ir["tick_angle"] = pinbench.callgrind([angle_exe, calls, "full"], f"{robot}_ifpc_tick", calls + angle_warm)
        ir["law"] = pinbench.callgrind([angle_exe, calls, "law"], f"{robot}_ifpc_tick", calls + angle_warm)
    name = robot
    result.rows += [
        Row(name, "terms", f"model terms, all (`{name}_terms`)", t["pinocchio_terms"], t["ifpc_terms"],
            ir.get("full"), ir.get("ifpc")),
        Row(name, "terms_angle", f"model terms for angle mode (Pinocchio without D11, vC1, g1; `{name}_terms_angle`)",
            t["pinocchio_angle"], t["ifpc_angle"], ir.get("angle"), ir.get("ifpc_angle")),
        Row(name, "tick", "full controller tick `ifpc_tick` (terms + control law)", None, tick_us, None, ir.get("tick")),
        Row(name, "tick_pinocchio", "tick with Pinocchio's terms (estimate: tick - terms + Pinocchio terms)",
            tick_us - t["ifpc_terms"] + t["pinocchio_terms"], tick_us,
            None if not ir else ir["tick"] - ir["ifpc"] + ir["full"], ir.get("tick")),
        Row(name, "tick_angle", "angle-mode tick `ifpc_tick` (-DIFPC_TORQUE=0) vs Pinocchio's angle-mode terms alone",
            t["pinocchio_angle"], angle_us, ir.get("angle"), ir.get("tick_angle")),
        Row(name, "law", "control law alone (the angle-mode tick, its terms evaluated beforehand)", None, law_us,
            None, ir.get("law")),
    ]


def _us(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f} us"


def _ir(x: float | None) -> str:
    return "-" if x is None else f"{x / 1000:.1f}k"


# Issue 12's targets on Talos (gcc -O2, generic x86-64, the same run as Pinocchio):
# (row key, what, met(ifpc us, ratio Pinocchio / ifpc), the target in words)
TARGETS = (
    ("terms", "`<prefix>_terms` vs Pinocchio computing the same terms", lambda us, ratio: ratio >= 12.0,
     "at least 12x"),
    ("tick_angle", "`ifpc_tick` (angle mode) median", lambda us, ratio: us <= 5.0, "at most 5 us"),
    ("tick_angle", "`ifpc_tick` (angle mode) vs Pinocchio's angle-mode terms alone", lambda us, ratio: ratio >= 4.0,
     "at least 4x"),
    ("law", "the control law alone", lambda us, ratio: us <= 1.5, "at most 1.5 us"),
)
TARGET_ROBOT = "talos_rf"


def targets(result: Result) -> list[str]:
    """One Markdown bullet per target of TARGETS for TARGET_ROBOT's rows (none if it was not measured)."""
    rows = {r.key: r for r in result.rows if r.robot == TARGET_ROBOT}
    out = []
    for key, what, met, words in TARGETS:
        if key not in rows:
            continue
        r = rows[key]
        ratio = r.pin_us / r.ifpc_us if r.pin_us else None
        got = f"{r.ifpc_us:.2f} us" + (f", {ratio:.1f}x" if ratio else "")
        out.append(f"* {what}: {words}: **{'met' if met(r.ifpc_us, ratio) else 'not met'}** ({got})")
    return out


def markdown(result: Result) -> str:
    cc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor())
    lines = [
        f"Generated by `python benchmarks/speed_table.py --reps {result.reps} --rounds {result.rounds} --write` on "
        f"{datetime.date.today().isoformat()} ({cpu}; {cc}; Pinocchio {pinbench.pin.__version__}). "
        f"Medians over {result.reps} calls each (the lowest of {result.rounds} runs); instructions per call from callgrind over "
        f"{result.calls} calls (tick: {result.calls} + the warm-up ticks).",
        "",
        "| robot | figure | Pinocchio | ifpc | ratio | instructions per call: Pinocchio / ifpc (ratio) |",
        "|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        ratio = "-" if r.pin_us is None else f"{r.pin_us / r.ifpc_us:.1f}x"
        ir = (f"{_ir(r.pin_ir)} / {_ir(r.ifpc_ir)}"
              + (f" ({r.pin_ir / r.ifpc_ir:.1f}x)" if r.pin_ir and r.ifpc_ir else ""))
        lines.append(f"| {r.robot} | {r.figure} | {_us(r.pin_us)} | {_us(r.ifpc_us)} | {ratio} | {ir} |")
    goals = targets(result)
    if goals:
        lines += ["", f"Targets (issue 12, {TARGET_ROBOT}):", "", *goals]
    lines.append("")
    lines.append("Cross-check before timing (64 random states, every field of `<prefix>_terms_t`, "
                 "max |Pinocchio - ifpc| / max |ifpc| per field, bound 1e-9): "
                 + ", ".join(f"{k} {v:.1e}" for k, v in result.checks.items()) + ".")
    return "\n".join(lines)


def write(table: str, doc: Path = DOC) -> None:
    pinbench.write_section(doc, BEGIN, END, "Pinocchio vs the generated code (issue 12)", table)


def run(robots: list[str], reps: int, calls: int, rounds: int = 1, runtime: Path = tick_benchmark.RUNTIME_C) -> Result:
    result = Result(reps=reps, calls=calls, rounds=rounds)
    with tempfile.TemporaryDirectory(prefix="speed_table-") as tmp:
        for robot in robots:
            measure(robot, reps, calls, rounds, Path(tmp), result, runtime)
    for r in result.rows:
        for x in (r.pin_us, r.ifpc_us, r.pin_ir, r.ifpc_ir):
            if x is not None and not (math.isfinite(x) and x > 0):
                raise RuntimeError(f"{r.robot} {r.figure}: not a positive number: {x}")
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=20000, help="calls of each kernel, and ticks (default 20000)")
    ap.add_argument("--callgrind-calls", type=int, default=200, help="calls under callgrind (0: skip callgrind)")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each timing; the lowest median is kept (default 3)")
    ap.add_argument("--robots", nargs="+", default=["talos_rf", "hrp2_sagittal"])
    ap.add_argument("--write", action="store_true", help=f"replace the speed-table section of {DOC.name}")
    ap.add_argument("--runtime", type=Path, default=tick_benchmark.RUNTIME_C,
                    help="the runtime's C sources the ticks are built from (default runtime/c)")
    args = ap.parse_args(argv)
    table = markdown(run(args.robots, args.reps, args.callgrind_calls, args.rounds, args.runtime.resolve()))
    print(table)
    if args.write:
        write(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
