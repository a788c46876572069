"""How fast the closed-loop scenarios run: simulated seconds per wall second, and where the time goes.

    python benchmarks/sim_speed.py                  # both scenarios, full length (18 s each)
    python benchmarks/sim_speed.py --duration 5 --scenario paper --json out.json

Per scenario: the closed-loop run (controller every 5 ms, MuJoCo physics every 0.5 ms), timed
in parts: physics (the servo interpolation and mj_step over a control period), measurement
(Harness.sample: state, contact and F/T wrenches, frames), controller (Reference from the
motion sample + the C controller's tick), the rest (logging, bookkeeping).  Setup (building
the world, compiling the controller on first use, sampling the motion) and the report
writing are not in the real-time factor.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def run(name: str, duration: float | None) -> dict:
    from ifpc.sim import harness as H
    from ifpc.sim import scenarios as S

    timers = {"physics": 0.0, "measure": 0.0, "controller": 0.0}
    calls = {"physics": 0, "measure": 0, "controller": 0}
    orig_advance, orig_sample, orig_call = H.Harness.advance, H.Harness.sample, S._ControllerPolicy.__call__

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
    try:
        # warm: compile the controller library once (cached) so it is not timed
        S.run_scenario(name, None, duration=0.05, progress=False, write=False, settle=0.0)
        for k in timers:
            timers[k], calls[k] = 0.0, 0
        t0 = time.perf_counter()
        res = S.run_scenario(name, None, duration=duration, progress=False, write=False)
        total = time.perf_counter() - t0
    finally:
        H.Harness.advance, H.Harness.sample, S._ControllerPolicy.__call__ = orig_advance, orig_sample, orig_call
    m = res.metrics
    loop = m["wall_time"]
    ticks = m["ticks"]
    settle_ticks = calls["measure"] - ticks  # the settling phase samples too
    return {
        "scenario": name, "robot": m["robot"], "sim_time": m["sim_time"], "loop_wall_time": loop,
        "realtime_factor": m["sim_time"] / loop, "total_wall_time_with_setup": total, "ticks": ticks,
        "ticks_per_s": ticks / loop, "physics_steps_per_tick": round(0.005 / m["timestep"]),
        "physics_s": timers["physics"], "measure_s": timers["measure"], "controller_s": timers["controller"],
        "us_per_tick": {k: 1e6 * timers[k] / max(calls[k], 1) for k in timers},
        "settle_ticks": settle_ticks, "fell": m["fell"],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", action="append", choices=("paper", "talos-one-foot"))
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: whole scenario)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    rows = [run(n, args.duration) for n in (args.scenario or ["paper", "talos-one-foot"])]
    print(f"{'scenario':<16} {'sim s':>6} {'wall s':>7} {'x RT':>6} {'ticks/s':>8} "
          f"{'physics us':>11} {'measure us':>11} {'ctrl us':>8}  (per 5 ms tick)")
    for r in rows:
        u = r["us_per_tick"]
        print(f"{r['scenario']:<16} {r['sim_time']:6.2f} {r['loop_wall_time']:7.2f} {r['realtime_factor']:6.2f} "
              f"{r['ticks_per_s']:8.0f} {u['physics']:11.0f} {u['measure']:11.0f} {u['controller']:8.0f}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
