"""The runtime's sub-commands of `ifpc` (registered by ifpc.derive.cli): check-motion.

    ifpc check-motion paper [--mu 1.0] [--scale 1.0] [--dt 0.005] [--csv margins.csv]

Exit codes: 0 feasible, 1 infeasible, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path


def _fail(msg: str) -> int:
    print(f"ifpc: {msg}", file=sys.stderr)
    return 2


def cmd_check_motion(args) -> int:
    from .feasibility import check_motion
    from .load import BuildError, load
    from .motion import SCENARIOS, UnknownScenario, generated_folder, scenario

    if args.scenario not in SCENARIOS:
        return _fail(str(UnknownScenario(f"unknown scenario '{args.scenario}' (valid: {', '.join(SCENARIOS)})")))
    if not (args.mu > 0 and math.isfinite(args.mu)):
        return _fail(f"--mu must be a positive number, got {args.mu}")
    if not (args.scale >= 0 and math.isfinite(args.scale)):
        return _fail(f"--scale must be a non-negative number, got {args.scale}")
    if args.dt is not None and not (args.dt > 0 and math.isfinite(args.dt)):
        return _fail(f"--dt must be a positive number, got {args.dt}")
    folder = args.folder or generated_folder(args.scenario)
    try:
        model = load(folder)
    except (FileNotFoundError, BuildError) as exc:
        return _fail(str(exc).splitlines()[0])
    try:
        sc = scenario(args.scenario, model, scale=args.scale, centred=args.centred)
    except ValueError as exc:
        return _fail(str(exc))
    rep = check_motion(sc, mu=args.mu, dt=args.dt)

    dt = args.dt or sc.dt
    print(f"{sc.name}: {sc.robot}{' (planar)' if sc.planar else ''}, {sc.duration:g} s sampled every {dt:g} s, "
          f"mu = {args.mu:g}, CoM amplitude scale = {args.scale:g}{', ellipse centred' if args.centred else ''}")
    if sc.description:
        print(f"  {sc.description}")
    peak, tp = rep.peak_zmp()
    print(f"  peak desired |ZMP - RF|{'':<16} {peak:9.4f} m  at t = {tp:6.3f} s")
    if sc.steady is not None:
        peak, tp = rep.peak_zmp(sc.steady)
        span = f"[{sc.steady[0]:g}, {sc.steady[1]:g}] s"
        print(f"  peak desired |ZMP - RF| in {span:<12} {peak:9.4f} m  at t = {tp:6.3f} s  (full amplitude)")
    labels = {"zmp_margin": "ZMP margin", "fz": "f_z", "friction_margin": "friction mu f_z - |f_t|"}
    phases = list(dict.fromkeys(rep.phase.tolist()))
    for ph in [None] + (phases if len(phases) > 1 else []):
        where = "" if ph is None else f" ({ph})"
        for k, (v, t) in rep.worst(ph).items():
            val = f"{v:9.4f}" if math.isfinite(v) else "     none"
            note = "  (f_z <= 0: no ZMP)" if not math.isfinite(v) else ""
            print(f"  worst {labels[k] + where:<33} {val} {rep.UNITS[k]:<2} at t = {t:6.3f} s{note}")
    if args.csv:
        _write_csv(Path(args.csv), rep)
    bad = [labels[k] + " violated" for k in rep.violations()]
    if args.kinematics:
        from .feasibility import check_reach

        reach = check_reach(sc, model)
        w = reach.worst()
        lost = f" (lost the path at t = {reach.t[-1]:g} s)" if reach.t[-1] < sc.duration - 1e-9 else ""
        print(f"  kinematics: inverse kinematics of {', '.join(reach.extremities) or 'no B-frame extremity'} "
              f"from theta0{lost}")
        print(f"  worst joint-limit margin{'':<14} {w['joint_margin'][0]:9.4f}    at t = {w['joint_margin'][1]:6.3f} s"
              f"  ({w['joint_margin'][2]})")
        print(f"  smallest Jacobian singular value{'':<6} {w['sigma_min'][0]:9.4f}    at t = {w['sigma_min'][1]:6.3f} s")
        first = reach.first_violation()
        if first is not None:
            bad.append(f"joint limits or reach ({first[1]} at t = {first[0]:.3f} s)")
    if bad:
        print(f"infeasible: {'; '.join(bad)}")
        return 1
    print("feasible")
    return 0


def _write_csv(path: Path, rep) -> None:
    with path.open("w") as f:
        f.write("t,phase,zmp_x,zmp_y,zmp_margin,fz,friction_margin\n")
        for i in range(rep.t.size):
            f.write(f"{rep.t[i]:.6f},{rep.phase[i]},{rep.zmp[i, 0]:.9g},{rep.zmp[i, 1]:.9g},"
                    f"{rep.zmp_margin[i]:.9g},{rep.fz[i]:.9g},{rep.friction_margin[i]:.9g}\n")


def register(subparsers) -> None:
    """Add the runtime's sub-commands to `ifpc`."""
    from .motion import SCENARIOS

    c = subparsers.add_parser("check-motion", help="check that a reference motion satisfies the contact conditions (eq. 7-10)",
                              description="Sample a scenario's reference and report the worst ZMP, f_z and friction "
                                          "margins. Exit 0 feasible, 1 infeasible, 2 bad input.")
    c.add_argument("scenario", help=f"scenario name ({', '.join(SCENARIOS)})")
    c.add_argument("--mu", type=float, default=1.0, help="friction coefficient (default 1.0)")
    c.add_argument("--scale", type=float, default=1.0, help="factor on the CoM oscillation amplitudes (default 1.0)")
    c.add_argument("--centred", action="store_true",
                   help="centre the CoM ellipse on the initial CoM (default: its top is the initial CoM)")
    c.add_argument("--dt", type=float, default=None, help="sampling period, s (default: the scenario's, 0.005)")
    c.add_argument("--folder", type=Path, default=None, help="generated folder (default: the scenario's committed one)")
    c.add_argument("--kinematics", action="store_true",
                   help="also follow the hand references by inverse kinematics: joint limits and singularities")
    c.add_argument("--csv", type=Path, default=None, help="write the margins over time to this CSV file")
    c.set_defaults(func=cmd_check_motion)
