"""The `ifpc` command: derive, verify, check-motion, sim, robustness.

    ifpc derive CONFIG [--out DIR] [--check] [--backend casadi|sympy] [--real double|float] [--latex PATH]
    ifpc verify FOLDER [--states N] [--seed N] [--tol X] [--no-mujoco]
    ifpc check-motion SCENARIO [--robot CONFIG | --folder FOLDER] [--mu 1.0] [--scale 1.0] [--dt 0.005] [--csv margins.csv]
    ifpc sim SCENARIO --out DIR [--robot CONFIG | --folder FOLDER] [--mode angle|torque] [--duration S] [--video] [--mu 1.0] [--scale 1.0]
             [--steps N] [--step-length M] [--step-time S]   (walk, talos-walk)
             [--push FX,FY,FZ@T[:D]]... [--mass-error F] [--com-error DX] [--delay K] [--noise SIGMA] [--seed N]
    ifpc robustness SCENARIO --out DIR [--quick] [--workers N | --scheduler tcp://host:port]

CONFIG and FOLDER may name a bundled robot ("talos", "hrp2_sagittal") instead of a path.
Every user error is one line on stderr, `ifpc: <what is wrong and where>`, with exit code 2;
a failed check exits 1 (verify: a term out of tolerance; check-motion: infeasible; sim: a check
of the run failed).
"""

from __future__ import annotations

import argparse
import csv
import difflib
import math
import sys
import time
from pathlib import Path

from . import bundled, registry
from .derive.config import ConfigError
from .manifest import Manifest, ManifestError


def _fail(msg: str) -> int:
    print(f"ifpc: {msg}", file=sys.stderr)
    return 2


class _UsageError(Exception):
    """A bad command line, already phrased as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (`ifpc: --mu must be ..., got ...`) instead of usage + message + exit."""

    def error(self, message):
        if message.startswith("argument "):
            option, _, rest = message[len("argument "):].partition(": ")
            option = option.split("/")[-1]
            message = f"{option} {rest}" if option.startswith("-") else f"{option}: {rest}"
        raise _UsageError(f"{message} (see `{self.prog} --help`)")


def _number(kind=float, *, low=None, high=None, low_open=False, unit=""):
    """An argparse type: a finite number of `kind` in [low, high] (low excluded with low_open)."""
    def convert(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        if low is not None and (value < low or (low_open and value == low)):
            what = ("a positive number" if low == 0 else f"> {low:g}") if low_open else \
                   ("a non-negative number" if low == 0 else f">= {low:g}")
            raise argparse.ArgumentTypeError(f"must be {what}{unit}, got {text}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g}{unit}, got {text}")
        return value
    return convert


def _derive_command(args) -> str:
    """The `ifpc derive` command line that regenerates what `args` checks."""
    parts = ["ifpc derive", str(args.config)]
    if args.out is not None:
        parts += ["--out", str(args.out)]
    if args.backend != "casadi":
        parts += ["--backend", args.backend]
    if args.real != "double":
        parts += ["--real", args.real]
    if args.latex is not None:
        parts += ["--latex", str(args.latex)]
    return " ".join(parts)


# -- derive ----------------------------------------------------------------------------
def cmd_derive(args) -> int:
    """Derive a config's folders: the one rooted at its support foot and, with a second_foot, the one
    rooted at the second foot (`<out>_second`); --check compares both with what is on disk."""
    from .derive.codegen import diff_folder, write_folder
    from .derive.pipeline import derive_all, second_dest

    t0 = time.perf_counter()
    if args.out is not None:
        for out in (args.out, second_dest(args.out)):
            if out.exists() and not out.is_dir():
                return _fail(f"--out {out}: exists and is not a folder")
    results = derive_all(bundled.config_path(args.config), out=args.out, backend=args.backend, real=args.real, latex=args.latex)
    res = results[0]
    if args.check:
        stale = 0
        for r in results:
            diff = diff_folder(r.files, r.dest)
            if r.latex is not None:
                path, text = r.latex
                if not path.is_file():
                    diff.append(f"missing file: {path}")
                elif path.read_text(encoding="utf-8") != text:
                    diff.extend(difflib.unified_diff(path.read_text(encoding="utf-8").splitlines(), text.splitlines(),
                                                     fromfile=f"{path} (on disk)", tofile=f"{path} (regenerated)", lineterm="", n=2))
            if diff:
                stale += 1
                print("\n".join(diff))
                print(f"ifpc: {r.dest} is out of date ({len(diff)} diff lines); regenerate with `{_derive_command(args)}`",
                      file=sys.stderr)
            else:
                print(f"{r.dest}: up to date ({len(r.files)} files, {time.perf_counter() - t0:.1f} s)")
        return 1 if stale else 0
    for r in results:
        write_folder(r.files, r.dest)
    stance = res.tree.stance
    if stance.posture_solved:
        print(f"no [posture] in {res.config.path.name}: solved the standing posture (ifpc.derive.posture); to keep or edit it, add")
        print("[posture]")
        for name, value in stance.posture.items():
            print(f"{name} = {value:.6f}")
    if res.config.sole is None:
        print(f"no [sole] in {res.config.path.name}: sole {stance.sole_source}" + (
            "" if stance.sole is None else " = " + ", ".join(f"{k} {v:.4f}" for k, v in stance.sole.as_dict().items())))
    if res.latex is not None:
        path, text = res.latex
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path} (closed-form D21, vC2, g2)")
    elapsed = time.perf_counter() - t0
    for r in results:
        ops = Manifest.load(r.dest).ops()
        rooted = "" if len(results) == 1 else f", rooted at {r.config.support_frame}"
        print(f"wrote {r.dest} ({len(r.files)} files{rooted}) in {elapsed:.1f} s; "
              f"ops: d21 {ops['d21']}, mass_matrix {ops['mass_matrix']}, terms {ops['terms']}")
    return 0


# -- verify ----------------------------------------------------------------------------
def cmd_verify(args) -> int:
    from .verify.checks import verify_folder

    return verify_folder(bundled.generated_folder(args.folder), states=args.states, seed=args.seed, tol=args.tol, mujoco=not args.no_mujoco)


# -- check-motion ----------------------------------------------------------------------
def cmd_check_motion(args) -> int:
    from .runtime.build import BuildError
    from .runtime.feasibility import check_motion
    from .runtime.load import load
    from .runtime.build import derived
    from .runtime.planning import generated_folder, scenario

    if args.scenario not in registry.names():
        return _fail(f"unknown scenario '{args.scenario}' (valid: {', '.join(registry.names())})")
    try:
        if args.robot is not None and args.folder is not None:
            return _fail("give --robot CONFIG or --folder FOLDER, not both")
        folder = (derived(bundled.config_path(args.robot)) if args.robot is not None else
                  bundled.generated_folder(args.folder) if args.folder else generated_folder(args.scenario))
        model = load(folder)
        sc = scenario(args.scenario, model, scale=args.scale, centred=args.centred, mu=args.mu)
    except (FileNotFoundError, BuildError, ConfigError, ValueError) as exc:
        return _fail(str(exc).splitlines()[0])
    rep = check_motion(sc, mu=args.mu, dt=args.dt)

    dt = args.dt or sc.dt
    print(f"{sc.name}: {sc.robot}{' (planar)' if sc.planar else ''}, {sc.duration:g} s sampled every {dt:g} s, "
          f"mu = {args.mu:g}, CoM amplitude scale = {args.scale:g}{', ellipse centred' if args.centred else ''}")
    if sc.description:
        print(f"  {sc.description}")
    for choice in sc.choices:
        print(f"  chosen: {choice}")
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
        from .runtime.feasibility import check_reach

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
    """The margins of a feasibility report over time, one row per sample."""
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(("t", "phase", "zmp_x", "zmp_y", "zmp_margin", "fz", "friction_margin"))
        for i in range(rep.t.size):
            w.writerow((f"{rep.t[i]:.6f}", rep.phase[i], *(f"{v:.9g}" for v in (
                rep.zmp[i, 0], rep.zmp[i, 1], rep.zmp_margin[i], rep.fz[i], rep.friction_margin[i]))))


# -- sim -------------------------------------------------------------------------------
def _push(text: str):
    """An argparse type: a push FX,FY,FZ@T[:D] (N, world axes, on the base body from t = T for D s, default 0.1)."""
    from .sim.faults import parse_push

    try:
        return parse_push(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cmd_sim(args) -> int:
    from .runtime.build import BuildError
    from .sim.faults import Faults
    from .sim.scenarios import ScenarioError, run_scenario
    from .sim.video import VideoUnavailable
    from .sim.walk import run_walk

    if args.scenario not in registry.names():
        return _fail(f"unknown scenario '{args.scenario}' (valid: {', '.join(registry.names())})")
    walk = {k: getattr(args, k) for k in ("steps", "step_length", "step_time") if getattr(args, k) is not None}
    faults = Faults(pushes=tuple(args.push), mass_error=args.mass_error, com_error=args.com_error,
                    delay=args.delay, noise=args.noise, seed=args.seed)
    folder = None if args.folder is None else bundled.generated_folder(args.folder)
    kind = registry.get(args.scenario).kind
    try:
        if kind == "walk":
            if args.mode != "angle" or faults.sensing or faults.pushes or args.mass_error or args.com_error:
                raise ScenarioError(f"scenario '{args.scenario}' runs in angle mode, without faults")
            res = run_walk(args.scenario, args.out, robot=args.robot, folder=folder, duration=args.duration,
                           progress=not args.quiet, mu=args.mu, settle=args.settle, video=args.video, **walk)
        elif walk:
            raise ScenarioError(f"--{next(iter(walk)).replace('_', '-')} is for a walk; scenario '{args.scenario}' is not one")
        else:
            res = run_scenario(args.scenario, args.out, duration=args.duration, robot=args.robot, folder=folder,
                               mu=args.mu, scale=args.scale, video=args.video, progress=not args.quiet,
                               settle=args.settle, faults=faults, mode=args.mode)
    except (ScenarioError, VideoUnavailable, FileNotFoundError, BuildError) as exc:
        return _fail(str(exc).splitlines()[0])
    return 0 if all(ok for _, ok, _ in res.checks) else 1


# -- robustness ------------------------------------------------------------------------
def _address(text: str) -> str:
    """An argparse type: a Dask scheduler address, scheme://host:port."""
    import re

    if not re.fullmatch(r"[a-z][a-z0-9+]*://[^\s/]+:\d{1,5}", text):
        raise argparse.ArgumentTypeError(f"must be a scheduler address like tcp://host:port, got {text!r}")
    return text


def _robustness_command(args) -> str:
    """The `ifpc robustness` command line of `args` (written into robustness.md)."""
    parts = ["ifpc robustness", args.scenario, "--out", str(args.out)]
    if args.quick:
        parts.append("--quick")
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    if args.scheduler is not None:
        parts += ["--scheduler", args.scheduler]
    return " ".join(parts)


def cmd_robustness(args) -> int:
    import os

    from .sim.robustness import MOMENTS, CampaignError, dask_executor, local_executor, run_campaign
    from .sim.robustness_report import summary_lines, write_outputs

    if args.scenario not in MOMENTS:
        return _fail(f"unknown scenario '{args.scenario}' (valid: {', '.join(MOMENTS)})")
    if args.scheduler is not None:
        executor, where = dask_executor(args.scheduler), f"Dask scheduler {args.scheduler}"
    else:
        n = args.workers or os.cpu_count()
        executor, where = local_executor(n), f"{n} local process{'es' * (n != 1)}"
    try:
        with executor as ex:
            c = run_campaign(args.scenario, quick=args.quick, executor=ex, where=where, progress=True)
    except CampaignError as exc:
        return _fail(str(exc))
    files = write_outputs(c, args.out, command=_robustness_command(args))
    print("\n".join(summary_lines(c)))
    print(f"  wrote {args.out}/ ({', '.join(f.name for f in files)})")
    return 1 if c["nominal"]["ifpc"]["fell"] else 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ifpc", description="Inertial Forces Posture Controller: model derivation, verification, runtime and simulation.")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("derive", help="derive the model terms of a robot config and emit C99")
    d.add_argument("config", help=f"robot config (TOML), or a bundled robot ({', '.join(bundled.names())})")
    d.add_argument("--out", type=Path, default=None, help="output folder (default: generated/<name>/, generated/<name>_sympy/ with --backend sympy); "
                                                           "a config with second_foot also writes <folder>_second, the model rooted at the second foot")
    d.add_argument("--check", action="store_true", help="do not write: fail with a diff if a folder is not what would be generated")
    d.add_argument("--backend", choices=("casadi", "sympy"), default="casadi", help="derivation: CasADi spatial recursions (default) or SymPy Euler-Lagrange (planar only)")
    d.add_argument("--real", choices=("double", "float"), default="double", help="C floating-point type")
    d.add_argument("--latex", type=Path, default=None, metavar="PATH",
                   help="with --backend sympy: also write the closed-form D21, vC2, g2 as Markdown with LaTeX to PATH")
    d.set_defaults(func=cmd_derive)

    v = sub.add_parser("verify", help="check a generated folder against Pinocchio and MuJoCo")
    v.add_argument("folder", help="a folder written by `ifpc derive`, or a bundled robot's name")
    v.add_argument("--states", type=_number(int, low=1, high=1_000_000), default=200, help="random states (default 200)")
    v.add_argument("--seed", type=_number(int, low=0, high=2**32 - 1), default=0, help="seed of the random states (default 0)")
    v.add_argument("--tol", type=_number(low=0, high=1, low_open=True), default=1e-10, help="max relative error of a double folder (default 1e-10); float folders use the per-term budget of docs/float.md")
    v.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo comparison")
    v.set_defaults(func=cmd_verify)

    names = ", ".join(registry.names())

    c = sub.add_parser("check-motion", help="check that a reference motion satisfies the contact conditions (eq. 7-10)",
                              description="Sample a scenario's reference and report the worst ZMP, f_z and friction "
                                          "margins. Exit 0 feasible, 1 infeasible, 2 bad input.")
    c.add_argument("scenario", help=f"scenario name ({names})")
    c.add_argument("--mu", type=_number(low=0, high=10, low_open=True), default=1.0, help="friction coefficient (default 1.0)")
    c.add_argument("--scale", type=_number(low=0, high=100), default=1.0, help="factor on the CoM oscillation amplitudes (default 1.0)")
    c.add_argument("--centred", action="store_true",
                   help="centre the CoM ellipse on the initial CoM (default: its top is the initial CoM)")
    c.add_argument("--dt", type=_number(low=0, high=1, low_open=True, unit=" s"), default=None, help="sampling period, s (default: the scenario's, 0.005)")
    c.add_argument("--folder", default=None, help="generated folder or bundled robot name (default: the scenario's committed one)")
    c.add_argument("--robot", default=None, metavar="CONFIG", help="robot config or bundled robot name, derived once per content (instead of --folder)")
    c.add_argument("--kinematics", action="store_true",
                   help="also follow the hand references by inverse kinematics: joint limits and singularities")
    c.add_argument("--csv", type=Path, default=None, help="write the margins over time to this CSV file")
    c.set_defaults(func=cmd_check_motion)

    s = sub.add_parser(
        "sim", help="run a scenario closed loop in MuJoCo and write log, metrics, figures and report",
        description="Simulate a scenario with the IFPC controller in angle mode (5 ms ticks, stiff joint servos) "
                    "and write log.csv, metrics.json, PNG figures (paper Figs. 5-10) and report.md to --out. "
                    "Exit 0 checks passed, 1 a check failed, 2 bad input.")
    s.add_argument("scenario", help=f"scenario name ({names})")
    s.add_argument("--out", type=Path, required=True, help="output folder")
    s.add_argument("--duration", type=_number(low=0, low_open=True, unit=" s"), default=None, help="simulated seconds (default: the whole scenario, 18 s)")
    s.add_argument("--video", action="store_true", help="also write video.mp4 (offscreen rendering, needs imageio-ffmpeg)")
    s.add_argument("--mu", type=_number(low=0, high=10, low_open=True), default=1.0, help="friction coefficient of floor and soles (default 1.0)")
    s.add_argument("--scale", type=_number(low=0, high=100), default=1.0, help="factor on the CoM oscillation amplitudes (default 1.0)")
    s.add_argument("--settle", type=_number(low=0, high=60, unit=" s"), default=None,
                   help="seconds standing with the servos holding the posture before the controller starts "
                        "(default: the scenario's, 0.5 s paper, 2 s talos-one-foot)")
    s.add_argument("--folder", default=None, help="generated folder or bundled robot name (default: the scenario's committed one)")
    s.add_argument("--robot", default=None, metavar="CONFIG", help="robot config or bundled robot name, derived once per content and cached (instead of --folder)")
    s.add_argument("--mode", choices=("angle", "torque"), default="angle",
                   help="angle: joint references to stiff position servos (default); torque: eq. 13's torques to motors with a low-gain joint PD")
    s.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    w = s.add_argument_group("walk", "scenarios of kind walk (walk, talos-walk)")
    w.add_argument("--steps", type=_number(int, low=1, high=1000), default=None, metavar="N", help="number of steps (default 10)")
    w.add_argument("--step-length", type=_number(low=0, high=1, unit=" m"), default=None, metavar="M", help="forward distance between consecutive footprints, m (default 0.15)")
    w.add_argument("--step-time", type=_number(low=0, high=10, low_open=True, unit=" s"), default=None, metavar="S", help="single-support time, s (default 0.8)")
    f = s.add_argument_group("faults", "injected into the simulated robot; the controller's generated model is unchanged")
    f.add_argument("--push", type=_push, action="append", default=[], metavar="FX,FY,FZ@T[:D]",
                   help="a force FX,FY,FZ in N (world axes) on the base body from t = T s for D s (default 0.1); "
                        "repeatable. Logged as push_fx, push_fy, push_fz (the last physics step before each tick)")
    f.add_argument("--mass-error", type=_number(low=-1, high=10, low_open=True), default=0.0, metavar="F",
                   help="scale the simulated link masses and inertias by 1 + F (default 0)")
    f.add_argument("--com-error", type=_number(low=-1, high=1, unit=" m"), default=0.0, metavar="DX",
                   help="shift the simulated base link's CoM by DX m along its x axis (default 0)")
    f.add_argument("--delay", type=_number(int, low=0, high=1000), default=0, metavar="K",
                   help="the controller gets each measurement (angles, rates, base pose and twist) K control periods "
                        "after it was taken; the tick-0 measurement until then (default 0)")
    f.add_argument("--noise", type=_number(low=0, high=1, unit=" rad"), default=0.0, metavar="SIGMA",
                   help="Gaussian encoder noise of SIGMA rad (or m) on the measured joint angles; the joint rates are "
                        "then the backward difference of consecutive noisy readings over the 5 ms control period, "
                        "(y_k - y_(k-1)) / dt, unfiltered, 0 at t = 0 (default 0: exact angles and rates). Logged as "
                        "sensed_theta_err, max |theta given - true theta|")
    f.add_argument("--seed", type=_number(int, low=0, high=2**32 - 1), default=0, metavar="N",
                   help="seed of every random draw (the encoder noise; default 0)")
    s.set_defaults(func=cmd_sim)

    r = sub.add_parser(
        "robustness", help="find by bisection the largest pushes and model/sensing errors survived, IFPC vs posture hold",
        description="For each push direction (+-x, and +-y in 3D) at three moments of the motion, each way of mass and "
                    "base CoM error, the measurement delay and the encoder noise, find by bisection the largest "
                    "magnitude the robot survives (the harness's fall detection never fires), with the IFPC "
                    "controller and with a baseline holding the initial posture with the servos alone. Writes "
                    "robustness.json, robustness.md and push_tolerance.png to --out. Exit 0 done, 1 the fault-free "
                    "IFPC run fell, 2 bad input.")
    r.add_argument("scenario", help=f"scenario name ({names})")
    r.add_argument("--out", type=Path, required=True, help="output folder")
    r.add_argument("--quick", action="store_true",
                   help="reduced campaign: the first moment only, 4 s runs for the model and sensing errors, coarser "
                        "tolerances (a few minutes on 2 cores)")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_number(int, low=1, high=1024), default=None, metavar="N",
                       help="local worker processes (default: os.cpu_count())")
    where.add_argument("--scheduler", type=_address, default=None, metavar="ADDRESS",
                       help="run the runs on the Dask distributed scheduler at tcp://host:port instead "
                            "(needs the dask extra: pip install 'ifpc[dask]'; the workers need ifpc installed)")
    r.set_defaults(func=cmd_robustness)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as exc:
        return _fail(str(exc))
    try:
        return args.func(args)
    except (ConfigError, ManifestError) as exc:
        print(f"ifpc: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ifpc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
