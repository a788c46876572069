#!/usr/bin/env python3
"""Record a controller input trace from the MuJoCo harness, read it back, replay it through the
Python-driven runtime (ifpc.runtime.controller), and read what the C program wrote.

    python examples/firmware_loop/ifpc_trace.py record paper build/paper.trace     # hrp2_sagittal
    python examples/firmware_loop/ifpc_trace.py record talos-one-foot build/talos.trace --duration 6
    python examples/firmware_loop/ifpc_trace.py replay build/paper.trace build/paper_py.csv --folder generated/hrp2_sagittal
    python examples/firmware_loop/ifpc_trace.py check     # both robots: record, build, run, compare, time

A trace holds what the controller was given at every 5 ms tick of a closed-loop run of an
`ifpc sim` scenario (sim/scenarios.py): the measured theta, dtheta and base pose, and the
references of that tick (motion generator output). Replaying it is open loop: the same inputs,
tick after tick, whatever the outputs - so the C program and the Python-driven runtime can be
compared number for number.

Binary format (native byte order, IEEE-754 doubles; main.c reads it; a float build rounds them):

    header, 64 bytes:  char magic[8] = "IFPCTRC2"
                       int32 nj, nt, ne, ticks, second_foot (-1: none), has_base_pose, 0, 0
                       double dt, then zero padding to 64 bytes
    reset state:       double theta0[nj], dtheta0[nj]
    gains:             every field of ifpc_gains_t in struct order (ints as doubles):
                       double kF_v[nt], kF_p[nt], kF_i[nt], kP_v[ne][nt], kP_p[ne][nt], kJ_v[nj],
                       kJ_p[nj], kC_p[nt], rcond_support, rcond_ext, limit_tol, integrate_measured,
                       kL_p[nj], limit_band[nj], limit_weight, armature[nj], inertia_weighted
    each tick:         double t, phase (0 single, 1 double),
                       theta[nj], dtheta[nj], base_pose[16] (B in S, row-major; zeros if none),
                       Q[nt], iQ[nt], iiQ[nt], ext_pose[ne][16], ext_vel[ne][nt], ext_acc[ne][nt],
                       posture[nj]

Recording wraps the scenario's own controller factory (whatever reset state and gains it
chooses are recorded), so the replay starts from the same memory with the same gains.
"""

from __future__ import annotations

import argparse
import dataclasses
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAGIC = b"IFPCTRC2"
MAGIC_V1 = b"IFPCTRC1"  # older traces: only the first 12 gains fields (the others: the C defaults)
INT_GAINS = ("integrate_measured", "inertia_weighted")
HEADER = struct.Struct("<8s8id")  # 8 + 32 + 8 = 48 bytes, padded to 64
HEADER_SIZE = 64
SCENARIO_FOLDERS = {"paper": "hrp2_sagittal", "talos-one-foot": "talos_rf"}


@dataclass
class Trace:
    nj: int
    nt: int
    ne: int
    dt: float
    second_foot: int           # extremity index, -1 for none
    theta0: np.ndarray         # (nj,)
    dtheta0: np.ndarray        # (nj,)
    t: np.ndarray              # (ticks,)
    phase: np.ndarray          # (ticks,) 0 single, 1 double
    theta: np.ndarray          # (ticks, nj)
    dtheta: np.ndarray         # (ticks, nj)
    base_pose: np.ndarray      # (ticks, 4, 4)
    Q: np.ndarray              # (ticks, nt)
    iQ: np.ndarray
    iiQ: np.ndarray
    ext_pose: np.ndarray       # (ticks, ne, 4, 4)
    ext_vel: np.ndarray        # (ticks, ne, nt)
    ext_acc: np.ndarray
    posture: np.ndarray        # (ticks, nj)
    gains: dict | None = None  # GAINS names -> arrays / floats (ifpc.runtime.controller.Gains fields)
    theta_ref: np.ndarray | None = None  # (ticks, nj) what the recorded run's controller answered (not stored)

    @property
    def ticks(self) -> int:
        return len(self.t)

    def _layout(self):
        nj, nt, ne = self.nj, self.nt, self.ne
        return [("t", ()), ("phase", ()), ("theta", (nj,)), ("dtheta", (nj,)), ("base_pose", (4, 4)),
                ("Q", (nt,)), ("iQ", (nt,)), ("iiQ", (nt,)), ("ext_pose", (ne, 4, 4)), ("ext_vel", (ne, nt)),
                ("ext_acc", (ne, nt)), ("posture", (nj,))]

    def _gains_layout(self):
        nj, nt, ne = self.nj, self.nt, self.ne
        return [("kF_v", (nt,)), ("kF_p", (nt,)), ("kF_i", (nt,)), ("kP_v", (ne, nt)), ("kP_p", (ne, nt)),
                ("kJ_v", (nj,)), ("kJ_p", (nj,)), ("kC_p", (nt,)), ("rcond_support", ()), ("rcond_ext", ()),
                ("limit_tol", ()), ("integrate_measured", ()), ("kL_p", (nj,)), ("limit_band", (nj,)),
                ("limit_weight", ()), ("armature", (nj,)), ("inertia_weighted", ())]

    def write(self, path) -> None:
        head = HEADER.pack(MAGIC, self.nj, self.nt, self.ne, self.ticks, self.second_foot, 1, 0, 0, self.dt)
        cols = [np.asarray(getattr(self, n), dtype="<f8").reshape(self.ticks, -1) for n, _ in self._layout()]
        body = np.concatenate(cols, axis=1)
        gains = np.concatenate([np.asarray(self.gains[n], dtype="<f8").reshape(-1) for n, _ in self._gains_layout()])
        with open(path, "wb") as f:
            f.write(head.ljust(HEADER_SIZE, b"\0"))
            f.write(np.concatenate([self.theta0, self.dtheta0, gains]).astype("<f8").tobytes())
            f.write(np.ascontiguousarray(body).tobytes())

    @classmethod
    def read(cls, path) -> "Trace":
        data = Path(path).read_bytes()
        magic, nj, nt, ne, ticks, second_foot, _, _, _, dt = HEADER.unpack_from(data)
        if magic not in (MAGIC, MAGIC_V1):
            raise ValueError(f"{path}: not an IFPC trace (magic {magic!r})")
        vals = np.frombuffer(data, dtype="<f8", offset=HEADER_SIZE)
        theta0, dtheta0 = vals[:nj].copy(), vals[nj:2 * nj].copy()
        proto = cls(nj, nt, ne, dt, second_foot, theta0, dtheta0, *([None] * 14))
        k = 2 * nj
        proto.gains = {}
        for name, shape in proto._gains_layout()[: 12 if magic == MAGIC_V1 else None]:
            n = int(np.prod(shape))
            v = vals[k:k + n].reshape(shape).copy()
            proto.gains[name] = float(v) if shape == () else v
            k += n
        width = sum(int(np.prod(s)) for _, s in proto._layout())
        body = vals[k:].reshape(ticks, width)
        k = 0
        for name, shape in proto._layout():
            n = int(np.prod(shape))
            setattr(proto, name, body[:, k:k + n].reshape((ticks, *shape)).copy())
            k += n
        return proto

    def gains_object(self):
        """The recorded gains as an ifpc.runtime.controller.Gains."""
        from ifpc.runtime.controller import Gains

        g = dict(self.gains)
        for name in INT_GAINS:
            if name in g:
                g[name] = bool(g[name])
        return Gains(**g)

    def reference(self, k: int):
        """The ifpc.runtime.controller.Reference of tick k."""
        from ifpc.runtime.controller import Phase, Reference

        return Reference(Q=self.Q[k], iQ=self.iQ[k], iiQ=self.iiQ[k], ext_pose=self.ext_pose[k], ext_vel=self.ext_vel[k],
                         ext_acc=self.ext_acc[k], posture=self.posture[k], phase=Phase(int(self.phase[k])))


def _phase(p) -> int:
    """0 single, 1 double support, from a Phase, an int or "single" / "double"."""
    from ifpc.runtime.controller import Phase

    return int(Phase[p.upper()]) if isinstance(p, str) else int(Phase(int(p)))


class _Recording:
    """A controller that records every tick's inputs (and theta_ref) and otherwise is the one it wraps."""

    def __init__(self, ctrl, ticks: list):
        self._ctrl, self._ticks = ctrl, ticks

    def __getattr__(self, name):
        return getattr(self._ctrl, name)

    def tick(self, theta, dtheta, ref, base_pose=None, phase=None):
        res = self._ctrl.tick(theta, dtheta, ref, base_pose=base_pose, phase=phase)
        self._ticks.append((np.array(theta, float), np.array(dtheta, float),
                            np.eye(4) if base_pose is None else np.array(base_pose, float).reshape(4, 4),
                            ref.copy(), ref.phase if phase is None else phase, res.theta_ref.copy()))
        return res


def record(scenario: str, path=None, *, duration: float | None = None, folder=None) -> Trace:
    """Run `scenario` closed loop in the MuJoCo harness (ifpc.sim.scenarios.run_scenario) and record
    every controller input, the reset state, the gains and the controller's theta_ref."""
    from ifpc.runtime import controller as controller_mod
    from ifpc.sim import scenarios

    rec: dict = {"ticks": [], "resets": []}
    default_factory = scenarios._make_controller

    def factory(*args, **kwargs):
        # the scenario's own factory, with Controller.reset spied on to record the reset state
        cls = controller_mod.Controller
        orig_reset = cls.reset

        def reset(self, theta0, dtheta0=None):
            t0 = np.array(theta0, float)
            rec["resets"].append((t0, np.zeros_like(t0) if dtheta0 is None else np.array(dtheta0, float)))
            return orig_reset(self, theta0, dtheta0)

        cls.reset = reset
        try:
            ctrl = default_factory(*args, **kwargs)
        finally:
            cls.reset = orig_reset
        if len(rec["resets"]) != 1:
            raise RuntimeError(f"scenario {scenario}: the controller factory reset {len(rec['resets'])} times (expected 1)")
        rec["ctrl"] = ctrl
        return _Recording(ctrl, rec["ticks"])

    scenarios.run_scenario(scenario, None, duration=duration, folder=folder, progress=False, write=False,
                           controller_factory=factory)
    ctrl, ticks = rec["ctrl"], rec["ticks"]
    n = len(ticks)
    nj, ne, nt = ctrl.nj, ctrl.ne, ctrl.nt
    g = ctrl.gains
    # every Gains field (the whole ifpc_gains_t), so that a trace reproduces any gains
    gains = {f.name: (np.asarray(getattr(g, f.name), float) if isinstance(getattr(g, f.name), np.ndarray)
                      else float(getattr(g, f.name))) for f in dataclasses.fields(g)}

    def stack(i, shape):
        return np.array([tk[i] for tk in ticks], dtype=float).reshape((n, *shape))

    refs = [tk[3] for tk in ticks]

    def per_ext(name, shape):
        return np.array([np.asarray(getattr(r, name), float).reshape(shape) for r in refs]).reshape((n, *shape))

    theta0, dtheta0 = rec["resets"][0]
    tr = Trace(nj, nt, ne, ctrl.dt, -1 if ctrl.second_foot is None else int(ctrl.second_foot), theta0, dtheta0,
               np.arange(n) * ctrl.dt, np.array([_phase(tk[4]) for tk in ticks], dtype=float),
               stack(0, (nj,)), stack(1, (nj,)), stack(2, (4, 4)),
               np.array([r.Q for r in refs], float).reshape(n, nt), np.array([r.iQ for r in refs], float).reshape(n, nt),
               np.array([r.iiQ for r in refs], float).reshape(n, nt),
               per_ext("ext_pose", (ne, 4, 4)), per_ext("ext_vel", (ne, nt)), per_ext("ext_acc", (ne, nt)),
               np.array([r.posture for r in refs], float).reshape(n, nj), gains, stack(5, (nj,)))
    if path is not None:
        tr.write(path)
    return tr


def replay(folder, trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """theta_ref (ticks, nj) and status (ticks,) of the Python-driven runtime ticked over the trace, open loop."""
    from ifpc.runtime.controller import Controller

    ctrl = Controller(folder, trace.dt, gains=trace.gains_object(),
                      second_foot=None if trace.second_foot < 0 else trace.second_foot)
    ctrl.reset(trace.theta0, trace.dtheta0)
    out = np.zeros((trace.ticks, trace.nj))
    status = np.zeros(trace.ticks, dtype=int)
    for k in range(trace.ticks):
        res = ctrl.tick(trace.theta[k], trace.dtheta[k], trace.reference(k), base_pose=trace.base_pose[k])
        out[k] = res.theta_ref
        status[k] = int(res.status)
    return out, status


def read_output(path) -> dict:
    """What main.c wrote: {'tick', 't', 'status', 'tick_ns', 'theta_ref' (ticks, nj)} and the summary comments."""
    lines = Path(path).read_text().splitlines()
    summary = {}
    rows = []
    header = None
    for line in lines:
        if line.startswith("#"):
            for part in line[1:].split():
                if "=" in part:
                    k, v = part.split("=", 1)
                    try:
                        summary[k] = float(v)
                    except ValueError:
                        summary[k] = v
        elif header is None:
            header = line.split(",")
        else:
            rows.append([float(x) for x in line.split(",")])
    a = np.array(rows, dtype=float).reshape(len(rows), len(header))
    cols = {h: i for i, h in enumerate(header)}
    th = [i for h, i in cols.items() if h.startswith("theta_ref")]
    return {"tick": a[:, cols["tick"]].astype(int), "t": a[:, cols["t"]], "status": a[:, cols["status"]].astype(int),
            "tick_ns": a[:, cols["tick_ns"]], "theta_ref": a[:, th], "summary": summary}


EXAMPLE = Path(__file__).resolve().parent
REPO = EXAMPLE.parents[1]


def build_example(folder, build_dir, *, cmake_args=()) -> Path:
    """Configure and build this example (CMakeLists.txt) for a generated folder; returns the executable."""
    import os
    import subprocess

    build_dir = Path(build_dir)
    for cmd in (["cmake", "-S", str(EXAMPLE), "-B", str(build_dir), f"-DIFPC_FOLDER={Path(folder).resolve()}", *cmake_args],
                ["cmake", "--build", str(build_dir), "-j", str(os.cpu_count() or 1)]):
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return build_dir / "firmware_loop"


def run_example(exe, trace_path, out_csv, *, period_ms: float = 0.0, repeat: int = 1, ticks: int | None = None) -> dict:
    """Run the C program over a trace file; returns read_output of what it wrote."""
    import subprocess

    cmd = [str(exe), str(trace_path), str(out_csv), "--period-ms", repr(float(period_ms)), "--repeat", str(repeat)]
    if ticks is not None:
        cmd += ["--ticks", str(ticks)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()}")
    return read_output(out_csv)


def tick_stats(out: dict) -> dict:
    """Tick times of a run (us): worst and percentiles over every tick and over the ticks that updated the references."""
    us = out["tick_ns"] * 1e-3
    ok = out["status"] >= 0
    stats = {"ticks": int(len(us)), "ok_ticks": int(ok.sum()),
             "worst_us": float(us.max()), "mean_us": float(us.mean()), "p99_us": float(np.percentile(us, 99))}
    if ok.any():
        stats.update(worst_ok_us=float(us[ok].max()), mean_ok_us=float(us[ok].mean()),
                     p99_ok_us=float(np.percentile(us[ok], 99)))
    return stats


def check(scenarios, build_root, *, duration=None, repeat: int = 5, paced_ticks: int = 400) -> list[dict]:
    """Record, build, run and compare, per scenario: the C program against the Python-driven runtime."""
    rows = []
    build_root = Path(build_root)
    build_root.mkdir(parents=True, exist_ok=True)
    for sc in scenarios:
        robot = SCENARIO_FOLDERS[sc]
        folder = REPO / "generated" / robot
        tpath = build_root / f"{sc}.trace"
        tr = record(sc, tpath, duration=duration)
        exe = build_example(folder, build_root / f"build-{robot}")
        py, py_status = replay(folder, tr)
        raw = run_example(exe, tpath, build_root / f"{robot}_raw.csv", period_ms=0.0, repeat=1)
        best = run_example(exe, tpath, build_root / f"{robot}_best.csv", period_ms=0.0, repeat=repeat)
        paced = run_example(exe, tpath, build_root / f"{robot}_paced.csv", period_ms=tr.dt * 1e3, repeat=1,
                            ticks=min(tr.ticks, paced_ticks))
        rows.append({
            "scenario": sc, "robot": robot, "ticks": tr.ticks,
            "max_abs_diff_vs_python": float(np.abs(raw["theta_ref"] - py).max()),
            "max_abs_diff_vs_recorded": float(np.abs(raw["theta_ref"] - tr.theta_ref).max()),
            "status_equal": bool(np.array_equal(raw["status"], py_status)),
            "raw": tick_stats(raw), "best_of_repeat": tick_stats(best) | {"repeat": repeat},
            "paced": {"ticks": int(paced["summary"]["ticks"]), "wall_s": paced["summary"]["wall_s"],
                      "overruns": int(paced["summary"]["overruns"]), **tick_stats(paced)},
        })
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Record, replay and inspect IFPC controller traces.")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run an `ifpc sim` scenario in MuJoCo and record the controller inputs")
    r.add_argument("scenario", choices=sorted(SCENARIO_FOLDERS))
    r.add_argument("out", type=Path)
    r.add_argument("--duration", type=float, default=None, help="seconds (default: the whole scenario)")
    r.add_argument("--folder", type=Path, default=None, help="generated folder (default: the scenario's robot)")
    q = sub.add_parser("replay", help="tick the Python-driven runtime over a trace; write theta_ref as CSV")
    q.add_argument("trace", type=Path)
    q.add_argument("out", type=Path)
    q.add_argument("--folder", type=Path, required=True, help="generated folder the trace was recorded with")
    c = sub.add_parser("check", help="record, build, run the C program and compare with the Python-driven runtime")
    c.add_argument("scenario", nargs="*", help=f"scenarios (default: {', '.join(sorted(SCENARIO_FOLDERS))})")
    c.add_argument("--build", type=Path, default=REPO / "build" / "firmware_loop")
    c.add_argument("--duration", type=float, default=None)
    c.add_argument("--repeat", type=int, default=5, help="runs of each tick for the best-of timing (default 5)")
    c.add_argument("--paced-ticks", type=int, default=400, help="ticks of the run paced at the trace's period (default 400)")
    args = p.parse_args(argv)
    if args.cmd == "check":
        import json

        bad = [x for x in args.scenario if x not in SCENARIO_FOLDERS]
        if bad:
            p.error(f"unknown scenario '{bad[0]}' (valid: {', '.join(sorted(SCENARIO_FOLDERS))})")

        rows = check(args.scenario or sorted(SCENARIO_FOLDERS), args.build, duration=args.duration, repeat=args.repeat,
                     paced_ticks=args.paced_ticks)
        print(json.dumps(rows, indent=2))
        ok = all(r["max_abs_diff_vs_python"] <= 1e-12 and r["status_equal"] for r in rows)
        return 0 if ok else 1
    if args.cmd == "record":
        tr = record(args.scenario, args.out, duration=args.duration, folder=args.folder)
        print(f"{args.out}: {tr.ticks} ticks of {tr.dt * 1e3:g} ms, nj {tr.nj}, nt {tr.nt}, ne {tr.ne}")
    else:
        tr = Trace.read(args.trace)
        th, st = replay(args.folder, tr)
        with open(args.out, "w") as f:
            f.write("tick,t,status," + ",".join(f"theta_ref{j}" for j in range(tr.nj)) + "\n")
            for k in range(tr.ticks):
                f.write(f"{k},{tr.t[k]!r},{st[k]}," + ",".join(repr(float(x)) for x in th[k]) + "\n")
        print(f"{args.out}: {tr.ticks} ticks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
