"""How fast the closed-loop scenarios run: simulated seconds per wall second, where the time goes, and the limit.

    python benchmarks/sim_speed.py                  # both scenarios, full length (18 s each), 3 runs each
    python benchmarks/sim_speed.py --runs 1 --duration 5 --scenario paper --json out.json
    python benchmarks/sim_speed.py --write          # and replace the sim-speed section of docs/benchmarks.md

Per scenario, in one run of this program:

* the closed loop (controller every 5 ms, MuJoCo physics every 0.5 ms) as `ifpc sim` runs it, `--runs`
  times; the real-time factor is the median over the runs of simulated time / wall time of the loop
  (Harness.run after the settling; setup, compiling the controller on first use, sampling the motion
  and writing the report are not in it).  The loop's time is split per 5 ms tick into physics
  (Harness.advance: loading the period's servo controls and mj_step over the period), measurement
  (Harness.sample: state, contact and F/T wrenches, frames), controller (the scenario's policy: the
  Reference from the motion sample, the C controller's tick through ctypes, the log columns) and the
  rest (Harness.command's servo interpolation, default_columns, Log.add);
* the raw limit: MuJoCo stepping the same model with the same options (the scenario's world, as
  `ifpc sim` builds it), placed at the scenario's initial posture with the servos holding it, one
  `mj_step(model, data, nstep=10)` call per 5 ms for the scenario's duration, nothing else (median
  over `--runs` runs).  The harness cannot run faster than this.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

DOC = HERE.parent / "docs" / "benchmarks.md"
BEGIN, END = "<!-- sim-speed:begin -->", "<!-- sim-speed:end -->"
SCENARIOS = ("paper", "talos-one-foot")
PARTS = ("physics", "measure", "controller")
#: issue 12: (real-time factor, share of the raw stepping rate) each scenario's loop should reach
TARGETS = {"paper": (20.0, None), "talos-one-foot": (6.0, 0.75)}


def closed_loop(name: str, duration: float | None) -> dict:
    """One closed-loop run of scenario ``name`` (after a short warm-up run), timed in parts (the loop's
    Harness.run only, not the settling before it)."""
    import mujoco

    from ifpc.sim import harness as H
    from ifpc.sim import scenarios as S

    timers = dict.fromkeys((*PARTS, "mj_step"), 0.0)
    calls = dict.fromkeys((*PARTS, "mj_step"), 0)
    orig_advance, orig_sample, orig_call = H.Harness.advance, H.Harness.sample, S._ControllerPolicy.__call__
    orig_run, orig_step = H.Harness.run, mujoco.mj_step
    cpu = []  # process CPU time of each Harness.run (the settling, then the loop)

    def run_cpu(*a, **k):
        for key in timers:  # keep the last run's (the loop's) times
            timers[key], calls[key] = 0.0, 0
        c0 = time.process_time()
        try:
            return orig_run(*a, **k)
        finally:
            cpu.append(time.process_time() - c0)

    def timed(key, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                timers[key] += time.perf_counter() - t0
                calls[key] += 1
        return wrapper

    H.Harness.advance = timed("physics", orig_advance)
    H.Harness.sample = timed("measure", orig_sample)
    S._ControllerPolicy.__call__ = timed("controller", orig_call)
    H.Harness.run = run_cpu
    mujoco.mj_step = timed("mj_step", orig_step)
    try:
        # warm: compile the controller library once (cached) so it is not timed
        S.run_scenario(name, None, duration=0.05, progress=False, write=False, settle=0.0)
        cpu.clear()
        t0 = time.perf_counter()
        res = S.run_scenario(name, None, duration=duration, progress=False, write=False)
        total = time.perf_counter() - t0
    finally:
        H.Harness.advance, H.Harness.sample, S._ControllerPolicy.__call__ = orig_advance, orig_sample, orig_call
        H.Harness.run, mujoco.mj_step = orig_run, orig_step
    m = res.metrics
    loop, ticks = m["wall_time"], m["ticks"]
    rest = max(loop - sum(timers[k] for k in PARTS), 0.0)
    per_tick = {k: 1e6 * timers[k] / max(ticks, 1) for k in (*PARTS, "mj_step")}
    return {
        "scenario": name, "robot": m["robot"], "sim_time": m["sim_time"], "loop_wall_time": loop,
        "realtime_factor": m["sim_time"] / loop, "loop_cpu_time": cpu[-1],
        "cpu_realtime_factor": m["sim_time"] / cpu[-1],
        "total_wall_time_with_setup": total, "ticks": ticks,
        "ticks_per_s": ticks / loop, "physics_steps_per_tick": round(m["control_dt"] / m["timestep"]),
        # per tick of the loop (the last tick samples and ticks the controller but does not advance)
        "us_per_tick": {**per_tick, "rest": 1e6 * rest / max(ticks, 1)},
        "mj_step_calls_per_tick": calls["mj_step"] / max(calls["physics"], 1),
        # MuJoCo's own time in the loop: the rate the loop's trajectory is stepped at, Python left out
        "in_loop_mujoco_realtime_factor": m["sim_time"] / max(timers["mj_step"], 1e-12), "fell": m["fell"],
    }


def raw_stepping(name: str, duration: float | None) -> dict:
    """MuJoCo alone on the scenario's model and options: its servos holding the initial posture, one
    ``mj_step(model, data, nstep)`` call per control period for the scenario's duration."""
    import mujoco

    from ifpc.sim import scenarios as S

    spec, model, config, sc, world, feas = S.prepare(name)
    m, d = world.model, world.data
    T = sc.duration if duration is None else float(duration)
    substeps = round(sc.dt / m.opt.timestep)
    ticks = int(round(T / sc.dt))
    world.place(sc.theta0)   # servo targets (ctrl) at theta0
    mujoco.mj_step(m, d, nstep=substeps)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        mujoco.mj_step(m, d, nstep=substeps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"sim_time": ticks * sc.dt, "wall_time": wall, "realtime_factor": ticks * sc.dt / wall,
            "cpu_time": cpu, "cpu_realtime_factor": ticks * sc.dt / cpu,
            "us_per_step": 1e6 * wall / (ticks * substeps), "nv": m.nv, "nu": m.nu, "ncon": int(d.ncon),
            "timestep": m.opt.timestep, "steps_per_tick": substeps}


def measure(name: str, duration: float | None, runs: int) -> dict:
    """The scenario's closed-loop runs and raw stepping runs (interleaved), with their medians."""
    loops, raws = [], []
    for _ in range(runs):
        loops.append(closed_loop(name, duration))
        raws.append(raw_stepping(name, duration))
    rt = statistics.median(r["realtime_factor"] for r in loops)
    raw_rt = statistics.median(r["realtime_factor"] for r in raws)
    cpu_rt = statistics.median(r["cpu_realtime_factor"] for r in loops)
    raw_cpu_rt = statistics.median(r["cpu_realtime_factor"] for r in raws)
    mid = sorted(loops, key=lambda r: r["realtime_factor"])[len(loops) // 2]  # the median run's split
    return {"scenario": name, "robot": mid["robot"], "runs": runs, "realtime_factor": rt,
            "realtime_factors": [r["realtime_factor"] for r in loops], "raw_realtime_factor": raw_rt,
            "raw_realtime_factors": [r["realtime_factor"] for r in raws], "raw_us_per_step":
            statistics.median(r["us_per_step"] for r in raws), "harness_over_raw": rt / raw_rt,
            "cpu_realtime_factor": cpu_rt, "raw_cpu_realtime_factor": raw_cpu_rt,
            "in_loop_mujoco_realtime_factor": statistics.median(r["in_loop_mujoco_realtime_factor"] for r in loops),
            "median_run": mid, "raw": raws[0]}


def markdown(rows: list[dict], duration: float | None) -> str:
    cpuinfo = Path("/proc/cpuinfo")
    cpu = next((ln.split(":", 1)[1].strip() for ln in (cpuinfo.read_text().splitlines() if cpuinfo.exists() else [])
                if ln.startswith("model name")), platform.processor() or platform.machine())
    sim = "the whole scenario" if duration is None else f"{duration:g} s of each scenario"
    runs = rows[0]["runs"] if rows else 0
    args = f"--runs {runs}" + ("" if duration is None else f" --duration {duration:g}")
    lines = [
        f"Generated by `python benchmarks/sim_speed.py {args} --write` on {datetime.date.today().isoformat()} "
        f"({cpu}; Python {platform.python_version()}; "
        f"MuJoCo {_mujoco_version()}); {sim}, median of {runs} runs, MuJoCo 0.5 ms physics, controller every 5 ms. "
        "Real-time factors from the wall time and, in brackets, from the process CPU time (less sensitive to "
        "other jobs on the machine).",
        "",
        "| scenario | simulated | harness: real-time factor (each run) | raw MuJoCo stepping, same model and options "
        "| harness / raw | MuJoCo's time in the loop "
        "| per 5 ms tick: physics (mj_step) / measurement / controller / rest |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m, u = r["median_run"], r["median_run"]["us_per_tick"]
        lines.append(
            f"| {r['scenario']} ({r['robot']}) | {m['sim_time']:.3g} s | **{r['realtime_factor']:.1f}x** "
            f"[{r['cpu_realtime_factor']:.1f}x] ({', '.join(f'{x:.1f}' for x in r['realtime_factors'])}) "
            f"| {r['raw_realtime_factor']:.1f}x [{r['raw_cpu_realtime_factor']:.1f}x], {r['raw_us_per_step']:.1f} us "
            f"per step | {100 * r['harness_over_raw']:.0f} % "
            f"[{100 * r['cpu_realtime_factor'] / r['raw_cpu_realtime_factor']:.0f} %] "
            f"| {r['in_loop_mujoco_realtime_factor']:.1f}x "
            f"| {u['physics']:.0f} ({u['mj_step']:.0f}) / {u['measure']:.0f} / {u['controller']:.0f} "
            f"/ {u['rest']:.0f} us |")
    verdicts = []
    for r in rows:
        goal = TARGETS.get(r["scenario"])
        if goal is None:
            continue
        rt_goal, raw_share = goal
        ok = r["realtime_factor"] >= rt_goal and (raw_share is None or r["harness_over_raw"] >= raw_share)
        what = f"at least {rt_goal:g}x real time" + ("" if raw_share is None else
                                                     f" and {100 * raw_share:.0f} % of the raw stepping rate")
        verdicts.append(f"{r['scenario']} {what}: **{'met' if ok else 'not met'}** "
                        f"({r['realtime_factor']:.1f}x, {100 * r['harness_over_raw']:.0f} %)")
    if verdicts:
        lines += ["", "Targets (issue 12): " + "; ".join(verdicts) + "."]
    return "\n".join(lines)


def _mujoco_version() -> str:
    import mujoco
    return mujoco.__version__


def write(table: str, doc: Path = DOC) -> None:
    import pinbench
    pinbench.write_section(doc, BEGIN, END, "Simulation speed (issues 5 and 12)", table)


def run(scenarios=SCENARIOS, duration: float | None = None, runs: int = 3) -> list[dict]:
    return [measure(n, duration, runs) for n in scenarios]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", action="append", choices=SCENARIOS)
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: whole scenario)")
    p.add_argument("--runs", type=int, default=3, help="runs of each scenario; the median is reported (default 3)")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--write", action="store_true", help=f"replace the sim-speed section of {DOC.name}")
    args = p.parse_args(argv)
    rows = run(args.scenario or SCENARIOS, args.duration, max(1, args.runs))
    print(f"{'scenario':<16} {'sim s':>6} {'x RT':>6} {'raw x RT':>9} {'ratio':>6} {'in-loop mj x RT':>16} "
          f"{'physics us':>11} {'mj_step us':>11} {'measure us':>11} {'ctrl us':>8} {'rest us':>8}  (per 5 ms tick)")
    for r in rows:
        m, u = r["median_run"], r["median_run"]["us_per_tick"]
        print(f"{r['scenario']:<16} {m['sim_time']:6.2f} {r['realtime_factor']:6.2f} {r['raw_realtime_factor']:9.2f} "
              f"{r['harness_over_raw']:6.2f} {r['in_loop_mujoco_realtime_factor']:16.2f} {u['physics']:11.0f} "
              f"{u['mj_step']:11.0f} {u['measure']:11.0f} {u['controller']:8.0f} {u['rest']:8.0f}")
    table = markdown(rows, args.duration)
    print()
    print(table)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    if args.write:
        write(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
