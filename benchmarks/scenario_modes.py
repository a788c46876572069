"""Every bundled scenario and `one-foot` on every bundled humanoid, in angle and in torque mode: wall times
(one-foot's first run, which derives and compiles, and a cached run) and the tracking figures side by side.

    python benchmarks/scenario_modes.py                  # full runs (18 s each), print the tables
    python benchmarks/scenario_modes.py --write          # and replace their sections of docs/benchmarks.md
    python benchmarks/scenario_modes.py --duration 2 --robots alexander   # a quick look

The first run of each robot uses an empty derive and compile cache (a temporary IFPC_CACHE_DIR), so it
times `ifpc derive` and the C compiles; the cached run reuses them. Each run is `ifpc sim` in a fresh
process (`--quiet`); the wall time is that process's. A robot the scenario refuses is listed with its
one-line reason.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pinbench import write_section  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "benchmarks.md"
ROBOTS = ("talos", "alexander", "simple_humanoid")
MODES = ("angle", "torque")
WALL = ("<!-- one-foot wall times: begin -->", "<!-- one-foot wall times: end -->")
MODES_TABLE = ("<!-- angle vs torque: begin -->", "<!-- angle vs torque: end -->")


def run(argv: list[str], out: Path, cache: Path) -> tuple[float, int, str, dict | None]:
    """(wall time s, exit code, stderr's last line, metrics.json or None) of one `ifpc sim` process."""
    env = {**os.environ, "IFPC_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-P", "-m", "ifpc.cli", "sim", *argv, "--out", str(out), "--quiet"],
                       env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    m = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").is_file() else None
    return wall, p.returncode, (p.stderr.strip().splitlines() or [""])[-1], m


def _rms(m: dict, name: str) -> str:
    """The RMS of a tracked signal over the whole run (its windows' RMS combined by sample count)."""
    tr = (m.get("tracking") or {}).get(name)
    if not tr:
        return "-"
    parts = [w for k, w in tr.items() if k != "unit" and w.get("rms") is not None]
    n = sum(w["n"] for w in parts)
    return "-" if not n else f"{(sum(w['rms'] ** 2 * w['n'] for w in parts) / n) ** 0.5:.3g}"


def _v(m: dict, key: str, scale: float = 1.0, fmt: str = "{:.2f}") -> str:
    v = m.get(key)
    v = v.get("value") if isinstance(v, dict) else v
    return "-" if v is None else fmt.format(v * scale)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds per run (default: each scenario's)")
    ap.add_argument("--robots", nargs="*", default=list(ROBOTS), help="bundled humanoids for one-foot")
    ap.add_argument("--write", action="store_true", help="replace the sections of docs/benchmarks.md")
    args = ap.parse_args()
    extra = [] if args.duration is None else ["--duration", str(args.duration)]
    work = Path(tempfile.mkdtemp(prefix="ifpc-modes-"))
    wall_rows, mode_rows = [], []
    for robot in args.robots:
        cache = work / f"cache-{robot}"
        first = run(["one-foot", "--robot", robot, *extra], work / f"{robot}-first", cache)
        cached = run(["one-foot", "--robot", robot, *extra], work / f"{robot}-cached", cache)
        ok = "pass" if first[1] == 0 else ("refused: " + first[2].removeprefix("ifpc: ") if first[3] is None else "checks fail")
        wall_rows.append(f"| {robot} | {first[0]:.1f} | {cached[0]:.1f} | {ok} |")
        print(wall_rows[-1], flush=True)
    cache = work / "cache-shared"
    cases = [(["paper"], "paper"), (["talos-one-foot"], "talos-one-foot")]
    cases += [(["one-foot", "--robot", r], f"one-foot {r}") for r in args.robots]
    for argv, label in cases:
        for mode in MODES:
            wall, rc, last, m = run([*argv, "--mode", mode, *extra], work / f"{label}-{mode}".replace(" ", "_"), cache)
            if m is None:
                mode_rows.append(f"| {label} | {mode} | refused | | | | | | | | |")
            else:
                failed = [c["name"] for c in m["checks"] if not c["pass"]]
                mode_rows.append(
                    f"| {label} | {mode} | {'pass' if not failed else 'FAIL: ' + '; '.join(failed)} | "
                    f"{_v(m, 'zmp_margin_min', 100)} | {_v(m, 'foot_tilt_max_deg', 1, '{:.3f}')} | "
                    f"{_v(m, 'foot_slip_max', 1000)} | {_rms(m, 'zmp_x')} | {_rms(m, 'fz')} | {_rms(m, 'ty')} | "
                    f"{_rms(m, 'com_x')} | {m.get('tau_sat_ticks', '-')} |")
            print(mode_rows[-1], flush=True)
    stamp = (f"Measured {datetime.date.today().isoformat()} on {platform.machine()} ({os.cpu_count()} cores), "
             f"`python benchmarks/scenario_modes.py{' --duration ' + str(args.duration) if extra else ''}`.")
    wall_table = "\n".join([
        stamp, "",
        "| robot | first run (derive + compile + 18 s), s | cached run, s | result |",
        "|---|---|---|---|", *wall_rows])
    modes_table = "\n".join([
        stamp, "ZMP margin: the smallest distance of the measured ZMP inside the support polygon; RMS over the "
        "whole run of measured - desired (ZMP x in m, f_z in N, t_y in N m, CoM x in m); saturation: ticks "
        "with a joint at its effort limit (torque mode).", "",
        "| scenario | mode | checks | ZMP margin, cm | tilt, deg | slip, mm | RMS zmp_x | RMS f_z | RMS t_y | RMS com_x | saturated ticks |",
        "|---|---|---|---|---|---|---|---|---|---|---|", *mode_rows])
    print(wall_table, modes_table, sep="\n\n")
    if args.write:
        write_section(DOC, *WALL, "one-foot wall times (issue 10)", wall_table)
        write_section(DOC, *MODES_TABLE, "Angle and torque mode side by side (issue 10)", modes_table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
