"""The simulator's sub-command of `ifpc` (registered by ifpc.derive.cli): sim.

    ifpc sim paper --out runs/paper [--duration 3] [--video] [--mu 1.0] [--scale 1.0]
    ifpc sim talos-one-foot --out runs/talos

Exit codes: 0 the run passed its checks, 1 a check failed (the robot fell, the foot
tilted, ...), 2 bad input (unknown scenario, missing frames, infeasible reference,
no video support): one line on stderr, nothing simulated.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

SCENARIO_NAMES = ("paper", "talos-one-foot")


def _fail(msg: str) -> int:
    print(f"ifpc: {msg}", file=sys.stderr)
    return 2


def cmd_sim(args) -> int:
    from ifpc.runtime.load import BuildError
    from ifpc.sim.scenarios import ScenarioError, run_scenario
    from ifpc.sim.video import VideoUnavailable

    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        return _fail(f"--duration must be a positive number of seconds, got {args.duration}")
    if not (args.scale >= 0 and math.isfinite(args.scale)):
        return _fail(f"--scale must be a non-negative number, got {args.scale}")
    if args.settle is not None and not (args.settle >= 0 and math.isfinite(args.settle)):
        return _fail(f"--settle must be a non-negative number of seconds, got {args.settle}")
    if not (args.mu > 0 and math.isfinite(args.mu)):
        return _fail(f"--mu must be a positive number, got {args.mu}")
    try:
        res = run_scenario(args.scenario, args.out, duration=args.duration, folder=args.folder, mu=args.mu,
                           scale=args.scale, video=args.video, progress=not args.quiet, settle=args.settle)
    except (ScenarioError, VideoUnavailable, FileNotFoundError, BuildError) as exc:
        return _fail(str(exc).splitlines()[0])
    return 0 if all(ok for _, ok, _ in res.checks) else 1


def register(subparsers) -> None:
    """Add `ifpc sim` to the `ifpc` command."""
    s = subparsers.add_parser(
        "sim", help="run a scenario closed loop in MuJoCo and write log, metrics, figures and report",
        description="Simulate a scenario with the IFPC controller in angle mode (5 ms ticks, stiff joint servos) "
                    "and write log.csv, metrics.json, PNG figures (paper Figs. 5-10) and report.md to --out. "
                    "Exit 0 checks passed, 1 a check failed, 2 bad input.")
    s.add_argument("scenario", help=f"scenario name ({', '.join(SCENARIO_NAMES)})")
    s.add_argument("--out", type=Path, required=True, help="output folder")
    s.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the whole scenario, 18 s)")
    s.add_argument("--video", action="store_true", help="also write video.mp4 (offscreen rendering, needs imageio-ffmpeg)")
    s.add_argument("--mu", type=float, default=1.0, help="friction coefficient of floor and soles (default 1.0)")
    s.add_argument("--scale", type=float, default=1.0, help="factor on the CoM oscillation amplitudes (default 1.0)")
    s.add_argument("--settle", type=float, default=None,
                   help="seconds standing with the servos holding the posture before the controller starts "
                        "(default: the scenario's, 0.5 s paper, 2 s talos-one-foot)")
    s.add_argument("--folder", type=Path, default=None, help="generated folder (default: the scenario's committed one)")
    s.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    s.set_defaults(func=cmd_sim)
