"""`ifpc sim walk`: locomotion with support exchange, two IFPC controllers, one per support foot.

    result = run_walk("walk", "runs/walk", robot="talos", steps=10, step_length=0.15)
    result.metrics["steps"], result.metrics["distance"], result.checks

The walking pattern (:mod:`ifpc.runtime.walking`: footsteps, ZMP preview control for the CoM, swing-foot
curves) is planned in W, the right (the config's support) sole frame at t = 0. The walk is cut into
segments at the landings: in segment k the controller of the foot that landed last (the foot that
supports in the segment's single support, helper rule of `Walk.support`) runs, on the generated model
rooted at that foot (the config's folder for the right foot, its `_second` folder for the left one; the
same joint order). Each segment is a `Scenario` in that foot's sole frame S_k, measured at the landing
(its position and yaw; the sole flat): the CoM and the other foot's curves of the plan seen from S_k
(`Moved`), double support then single support, the hands held in B. At an exchange the new controller
starts from the old one's joint references (`Controller.reset(theta_ref, dtheta_ref)`): the integrals of
eq. 20 restart at zero with the segment's references, whose eq. 5 integrals start at the exchange too,
so the integral errors restart at zero about the new support point.

The feasibility check (eqs. 7-10: ZMP inside the support polygon, f_z > 0, friction) runs on the whole
plan before simulating. log.csv has, per 5 ms tick, `support` (right, left or double: the feet whose
contact carries more than 1 % of the weight, measured; `none` in the air), `planned` (the plan's phase), `com_x/y/z`, the
measured `zmp_x`, `zmp_y` and the desired `zmp_x_ref`, `zmp_y_ref` in W, and `rf_x`, `rf_y`, `lf_x`,
`lf_y` (the sole centres in W); metrics.json has `fell`, `t_fall`, `steps` (completed single-support
phases), `distance` (CoM forward progress, m), `realtime_factor` and the figures of the checks.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ifpc.conventions import Sole, convex_hull, polygon_margin, zmp_from_wrench
from ifpc.runtime.curves import Blend, Constant, Moved
from ifpc.runtime.feasibility import check_wrenches
from ifpc.runtime.planning import Unstandable, held, planned_angular_momentum
from ifpc.runtime.references import ExtremityPlan, Scenario, controller_reference
from ifpc.sim.harness import Command, Harness, posture_hold
from ifpc.sim.scenarios import (RunResult, ScenarioError, _check_statics, _config_of, _folder, _json_default, evaluate,
                                 sim_spec, static_torques)
from ifpc.sim.world import WorldOptions, build_world

__all__ = ["run_walk", "WALK_OPTIONS"]

#: the walk options a command line may override, and their `[motion]` keys
WALK_OPTIONS = ("steps", "step_length", "step_time")
FEET = ("right", "left")


@dataclass
class Segment:
    """One support segment: from a landing (or t = 0) to the next landing, on one foot's controller."""

    foot: str              # "right" or "left": the support foot of the segment
    t0: float
    t1: float
    lift: float | None     # when its single support starts (the other foot lifts), None: double to the end


def _segments(plan) -> list[Segment]:
    """The segments of a walk: cut at every landing (Walk.steps' t1), each on the foot that landed last."""
    out, t0, foot = [], 0.0, "right"
    for step in plan.steps:
        out.append(Segment(foot, t0, step.t1, step.t0))
        t0, foot = step.t1, step.foot
    out.append(Segment(foot, t0, plan.duration, None))
    return out


def _flat(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The pose (4x4) of a sole frame laid flat: its position, and its yaw about z only."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:3, 3] = p
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


class _Side:
    """One support foot: its generated model, its controller, its names, its sole."""

    def __init__(self, model, ctrl, other_ext: str, sole: Sole, other_sole: Sole):
        self.model, self.ctrl, self.other_ext, self.sole, self.other_sole = model, ctrl, other_ext, sole, other_sole


#: the landing: the swing foot's reference sinks this far below the ground over the last LANDING_SHARE of its
#: step (the foot lands on the floor, not a tracking error above it), m
LANDING_DEPTH = 0.002
LANDING_SHARE = 0.2
#: a foot stands (log.csv's `support`) while its contact carries more than this share of the weight
CONTACT_LOAD = 0.01
#: the exchange happens at the first tick from EXCHANGE_EARLY s before the planned landing at which the landing
#: foot carries EXCHANGE_LOAD of the weight, at the latest EXCHANGE_LATE s after it
EXCHANGE_EARLY, EXCHANGE_LATE, EXCHANGE_LOAD = 0.1, 0.3, 0.05


class _WalkPolicy:
    """Ticks the controller of the current segment; exchanges at the landings (see the module docstring)."""

    def __init__(self, plan, sides: dict, world, theta_posture, dt: float, mass: float, g0: float):
        self.plan, self.sides, self.world, self.dt = plan, sides, world, dt
        self.theta_posture, self.mass, self.g0 = theta_posture, mass, g0
        self.segments = _segments(plan)
        self.k = -1
        self.origin = 0.0           # when the current segment started (its Scenario's t = 0)
        self.refs, self.T_WS, self.T_SW = None, np.eye(4), np.eye(4)   # T_SW: _inv(T_WS)
        self.last = None
        self.prev_twist = None
        self.first_error = None
        self.exchanges = []
        self.plan_failures = []     # (t, why) of the segments whose kinematic plan failed (L_G = 0 there)

    def _foot(self, foot: str):
        return self.world.feet[FEET.index(foot)]

    def _start(self, k: int, t: float, s) -> None:
        """Start segment k at time t on the measured sole pose of its support foot: its Scenario, references,
        controller."""
        seg = self.segments[k]
        side = self.sides[seg.foot]
        other = FEET[1 - FEET.index(seg.foot)]
        R, p = s.feet[self._foot(seg.foot).name]
        self.T_WS = T = np.eye(4) if k == 0 and seg.foot == "right" else _flat(R, p)  # W is the right sole at t = 0
        Rt, pt = T[:3, :3].T, -T[:3, :3].T @ T[:3, 3]
        theta = self.last.theta_ref if self.last is not None else s.state.theta
        Ro, po = s.feet[self._foot(other).name]
        self.T_SW = _inv(T)
        other_pose = self.T_SW @ _flat(Ro, po)   # the other foot, on the ground, in S_k
        # its reference: where it is (a constraint must not pull a foot on the ground), then, from its lift-off,
        # the plan's swing to the next footprint (the offset blended out over the step)
        swing = Moved(self.plan.feet[other], t, Rt, pt)
        offset = tuple(other_pose[:3, 3] - swing.derivs(0.0)[0, 0])
        swing = swing + Constant(offset)
        if seg.lift is not None:  # and lands LANDING_DEPTH into the floor
            step = seg.t1 - seg.lift
            swing = (swing + Blend(tuple(-np.asarray(offset)), seg.lift - t, seg.t1 - t)
                     + Blend((0.0, 0.0, -LANDING_DEPTH), seg.t1 - LANDING_SHARE * step - t, seg.t1 - t))
        plans = {side.other_ext: ExtremityPlan("S", swing, other_pose[:3, :3].copy())}
        # the hands, held in B where the joint references put them
        plans.update(held(side.model, theta, [n for n in side.model.extremity_names if n != side.other_ext]))
        phases = ((0.0, "double"),) + (((max(seg.lift - t, self.dt), "single"),) if seg.lift is not None else ())
        duration = (seg.t1 + EXCHANGE_LATE if k + 1 < len(self.segments) else self.plan.duration) - t
        sc = Scenario(name=f"walk segment {k}", robot=side.model.name, duration=duration, dt=self.dt, mass=self.mass,
                      planar=False, com=Moved(self.plan.com, t, Rt, pt), extremities=plans, phases=phases,
                      sole=side.sole, second_sole=(other_pose, side.other_sole), theta0=self.theta_posture, g0=self.g0)
        try:  # L_G of the segment's kinematic plan with the base level (as one-foot's)
            sc = replace(sc, angular_momentum=planned_angular_momentum(side.model, sc, start=theta)[0])
        except Unstandable as exc:  # the robot is off its plan: L_G = 0 for this segment, and say so
            self.plan_failures.append((t, str(exc)))
        n = int(round(duration / self.dt)) + 1
        self.refs = sc.sample_many(np.minimum(np.arange(n) * self.dt, duration))
        if self.last is None:
            side.ctrl.reset(s.theta_servo, np.zeros_like(s.theta_servo))
        else:  # the exchange: the new controller continues the old one's joint references (inside the limits,
            # which its reset requires: the old controller may hold a reference up to limit_tol beyond them)
            r = side.model.manifest.robot
            side.ctrl.reset(np.clip(self.last.theta_ref, r.theta_min, r.theta_max), self.last.dtheta_ref)
            self.exchanges.append(t)
        self.k, self.origin, self.prev_twist = k, t, None

    def _landed(self, t: float, s) -> bool:
        """Whether segment k's swing foot has landed: loaded, from shortly before its planned landing, or late."""
        seg, nxt = self.segments[self.k], self.segments[self.k + 1]
        if t < seg.t1 - EXCHANGE_EARLY:
            return False
        fz = s.foot_wrenches[self._foot(nxt.foot).name][2]
        return fz > EXCHANGE_LOAD * self.mass * self.g0 or t >= seg.t1 + EXCHANGE_LATE - 1e-9

    def __call__(self, t, s):
        if self.k < 0:
            self._start(0, t, s)
        elif self.k + 1 < len(self.segments) and self._landed(t, s):
            self._start(self.k + 1, t, s)
        side = self.sides[self.segments[self.k].foot]
        st = s.state
        T_SW = self.T_SW
        base = T_SW @ st.base_pose
        twist = np.concatenate([T_SW[:3, :3] @ st.base_twist[:3], T_SW[:3, :3] @ st.base_twist[3:]])
        # the base acceleration, for the swing foot's S-frame reference: the measured twist differenced over a tick
        acc = None if self.prev_twist is None else (twist - self.prev_twist) / self.dt
        self.prev_twist = twist
        ref = self.refs[min(int(round((t - self.origin) / self.dt)), len(self.refs) - 1)]
        cref = controller_reference(ref, side.model, st.theta, st.dtheta, base_pose=base, base_twist=twist,
                                    base_acc=acc)
        res = side.ctrl.tick(st.theta, st.dtheta, cref, base_pose=base)
        dtheta_ref = res.dtheta_ref
        if not res.ok:
            dtheta_ref = np.zeros_like(dtheta_ref)
            if self.first_error is None:
                self.first_error = (t, res.status.name)
        else:
            self.last = res
        row = self._row(t, s, res)
        zr = self.T_WS[:3, :3] @ np.array([ref.zmp[0], ref.zmp[1], 0.0]) + self.T_WS[:3, 3]
        row["zmp_x_seg"], row["zmp_y_seg"] = zr[0], zr[1]   # the desired ZMP of the segment's references (with L_G)
        return Command(res.theta_ref, dtheta_ref, row=row)

    def _row(self, t, s, res) -> dict:
        loaded = [foot for foot, f in zip(FEET, self.world.feet)
                  if s.foot_wrenches[f.name][2] > CONTACT_LOAD * self.mass * self.g0]
        phase = "double" if len(loaded) == 2 else (loaded[0] if loaded else "none")
        # the measured ground wrench (the sample's, about the right sole) about W's origin, and its ZMP
        w = np.concatenate([s.wrench[:3], s.wrench[3:] + np.cross(s.rf, s.wrench[:3])])
        zmp = zmp_from_wrench(w) if w[2] > 1e-6 else (math.nan, math.nan)
        zr = self.plan.zmp(t)[0]
        com = self.plan.com.derivs(t)[0, 0]
        row = {"support": phase, "planned": self.plan.phase(t), "zmp_x": zmp[0], "zmp_y": zmp[1], "zmp_x_ref": zr[0], "zmp_y_ref": zr[1],
               "com_x_ref": com[0], "com_y_ref": com[1], "com_z_ref": com[2], "status": res.status.name,
               "controller": self.segments[self.k].foot}
        Rb = s.state.base_pose[:3, :3]  # the base's roll, pitch, yaw in W (z-y-x Euler angles), rad
        row.update(base_roll=math.atan2(Rb[2, 1], Rb[2, 2]), base_pitch=-math.asin(max(-1.0, min(1.0, Rb[2, 0]))),
                   base_yaw=math.atan2(Rb[1, 0], Rb[0, 0]))
        for foot, f in zip(FEET, self.world.feet):
            R, p = s.feet[f.name]
            c = p + R @ np.array([*f.sole.centre, 0.0])
            row[f"{foot[0]}f_x"], row[f"{foot[0]}f_y"], row[f"{foot[0]}f_z"] = c
        return row


def _feasibility(plan, soles: dict[str, Sole], mass: float, g0: float, mu: float, dt: float) -> dict:
    """The plan's wrenches checked (ifpc.runtime.feasibility.check_wrenches, eqs. 7-10 with L_G = 0) about W's
    origin: the ZMP inside the standing sole in single support and inside the hull of both soles in double
    support, f_z > 0, friction; the worst (margin, t) of each."""
    ts = np.arange(int(round(plan.duration / dt)) + 1) * dt
    c = plan.com.derivs(ts)
    f = mass * (c[2] + np.array([0.0, 0.0, g0]))
    Q6 = np.hstack([f, np.cross(c[0], f)])      # eq. 2 about W's origin, L_G = 0
    # one support polygon per phase of the plan (its standing feet do not move in it)
    phase = np.searchsorted([t0 for t0, _ in plan.phases], ts, side="right") - 1
    polygons = {str(i): convex_hull(np.vstack([soles[foot].corners(np.eye(3), plan.feet[foot].derivs(t0)[0, 0])
                                              for foot in (FEET if ph == "double" else (ph,))]))
                for i, (t0, ph) in enumerate(plan.phases)}
    rep = check_wrenches("walk", ts, Q6, phase.astype(str), polygons, mu)
    double = np.array([plan.phases[i][1] == "double" for i in phase])

    def worst(sel) -> tuple[float, float]:
        k = int(np.argmin(np.where(sel, rep.zmp_margin, np.inf)))
        return float(rep.zmp_margin[k]), float(ts[k])

    return {"zmp_single": worst(~double), "zmp_double": worst(double), "fz_min": float(rep.fz.min()),
            "friction": float(rep.friction_margin.min())}


def _second_folder(model) -> Path:
    """The generated folder rooted at the robot's second foot (written by ifpc derive beside the first)."""
    other = model.manifest.other_folder
    if other is None or not other.is_dir():
        raise ScenarioError(f"{model.folder}: no folder rooted at the second foot beside it "
                            f"(ifpc derive writes <folder>_second for a config with second_foot)")
    return other


def run_walk(name: str, out=None, *, robot=None, folder=None, steps: int | None = None,
             step_length: float | None = None, step_time: float | None = None, duration: float | None = None,
             progress: bool = True, write: bool = True, mu: float = 1.0, timestep: float = 0.0005,
             settle: float | None = None, video: bool = False) -> RunResult:
    """Plan, check and simulate a walk of registered scenario `name` (kind "walk"); write its outputs to `out`."""
    from ifpc import registry
    from ifpc.runtime import load
    from ifpc.runtime.controller import Controller
    from ifpc.runtime.walking import stance, walk
    from ifpc.sim.metrics import compute_metrics
    from ifpc.sim.report import summary_lines, write_report

    wall0 = time.perf_counter()
    defn = registry.get(name)
    motion = dict(defn.motion)
    for key, value in (("steps", steps), ("step_length", step_length), ("step_time", step_time)):
        if value is not None:
            motion[key] = value
    if not (int(motion["steps"]) >= 1 and float(motion["step_length"]) >= 0 and float(motion["step_time"]) > 0):
        raise ScenarioError("--steps must be >= 1, --step-length >= 0 and --step-time > 0")
    m1 = load(_folder(defn, folder, robot))
    config = _config_of(m1)
    r1 = m1.manifest.robot
    if r1.second_foot is None:
        raise ScenarioError(f"{config.path}: no second_foot: scenario '{name}' needs the other foot "
                            f"(add second_foot = \"<extremity name>\"; extremities: {', '.join(m1.extremity_names)})")
    m2 = load(_second_folder(m1))
    if list(m2.joint_names) != list(m1.joint_names):
        raise ScenarioError(f"{m2.folder}: its joint order differs from {m1.folder}'s")
    config = replace(config, sole=r1.sole, second_sole=r1.second_sole)
    theta0 = np.asarray(r1.posture, dtype=float)
    try:
        kw = stance(m1, theta0)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    plan = walk(int(motion["steps"]), float(motion["step_length"]), float(motion["step_time"]),
                float(motion["double_time"]), kw["step_width"], kw["com_height"], kw["sole"],
                second_sole=kw["second_sole"], lift=float(motion["lift"]), rest=float(motion["rest"]),
                com0=kw["com0"], dt=defn.dt)
    soles = {"right": r1.sole, "left": r1.second_sole}
    feas = _feasibility(plan, soles, float(m1.mass), float(r1.g0), mu, defn.dt)
    if feas["zmp_single"][0] < 0 or feas["zmp_double"][0] < 0 or feas["fz_min"] <= 0 or feas["friction"] < 0:
        (v, tv) = min(feas["zmp_single"], feas["zmp_double"])
        raise ScenarioError(f"infeasible walk for scenario '{name}': ZMP margin {v:.4g} m at t = {tv:.3f} s, "
                            f"min f_z {feas['fz_min']:.4g} N, friction margin {feas['friction']:.4g} N; nothing simulated")
    T = plan.duration if duration is None else float(duration)
    if not (0 < T <= plan.duration + 1e-9):
        raise ScenarioError(f"--duration must be in (0, {plan.duration:g}] s for this walk, got {duration}")

    spec = sim_spec(defn, m1, config)
    options = WorldOptions(timestep=timestep, mu=mu, feet=spec.feet, servo=spec.servo, servo_inertia="feet",
                           visual_meshes=video)
    world = build_world(config, m1.joint_names, options=options, posture=theta0)
    recorder = None
    if video:
        from ifpc.sim.video import VideoRecorder

        if out is None:
            raise ScenarioError("--video needs --out")
        Path(out).mkdir(parents=True, exist_ok=True)
        recorder = VideoRecorder(world, Path(out) / "video.mp4", control_dt=defn.dt)  # fails early and clearly
    _check_statics(name, m1, static_torques(m1, theta0, (r1.sole, r1.second_sole), r1.second_foot, mu), world)
    h = Harness(world, control_dt=defn.dt, frames={e.name: f"ifpc_ext_{e.name}" for e in config.extremities})
    h.reset(theta0)
    settle = spec.settle if settle is None else float(settle)
    if settle > 0:
        h.run(posture_hold(theta0), settle, stop_on_fall=True)
    sides = {"right": _Side(m1, Controller(m1.folder, defn.dt), r1.second_foot, r1.sole, r1.second_sole),
             "left": _Side(m2, Controller(m2.folder, defn.dt), m2.manifest.robot.second_foot, m2.manifest.robot.sole,
                           m2.manifest.robot.second_sole)}
    policy = _WalkPolicy(plan, sides, world, theta0, defn.dt, float(m1.mass), float(r1.g0))
    def filmed(t, s):
        recorder.maybe_capture(t, s, zmp_ref=plan.zmp(t)[0] - s.rf[:2])  # the desired ZMP relative to RF
        return policy(t, s)

    try:
        log = h.run(policy if recorder is None else filmed, T, progress=f"ifpc sim {name}" if progress else False)
    finally:
        if recorder is not None:
            recorder.close()

    metrics = compute_metrics(log, windows={"walk": (0.0, T)}, polygons=None, planar=False,
                              extra={"settle": settle, "timestep": timestep, "control_dt": defn.dt, "mu": mu})
    metrics.update(_walk_metrics(log, plan, soles, T))
    metrics.update(scenario=name, robot=m1.name, walk={k: motion[k] for k in ("steps", "step_length", "step_time",
                                                                            "double_time", "lift", "rest")},
                   plan_feasibility=feas, exchanges=len(policy.exchanges), plan_failures=policy.plan_failures,
                   controller_error_t=None if policy.first_error is None else policy.first_error[0],
                   controller_error=None if policy.first_error is None else policy.first_error[1],
                   total_wall_time=time.perf_counter() - wall0)
    checks = evaluate(spec, metrics, T)
    outp = None
    if write and out is not None:
        outp = Path(out)
        outp.mkdir(parents=True, exist_ok=True)
        log.write_csv(outp / "log.csv")
        figures = _plots(log, plan, soles, outp)
        metrics["checks"] = [{"name": n, "pass": ok, "value": v} for n, ok, v in checks]
        (outp / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
        desc = (f"{m1.name} walks {motion['steps']} steps of {float(motion['step_length']):g} m, "
                f"{float(motion['step_time']):g} s single support, {float(motion['double_time']):g} s double support, "
                f"stance {kw['step_width']:.3f} m, CoM at {kw['com_height']:.3f} m (ZMP preview control); "
                f"simulated {T:g} s of {plan.duration:g} s; two controllers ({m1.name}, {m2.name}) exchanged "
                f"{len(policy.exchanges)} times.")
        notes = []
        if recorder is not None:
            from ifpc.sim.video import LEGEND
            notes.append(f"[video.mp4](video.mp4): {recorder.frames} frames at {recorder.fps} fps, offscreen "
                         f"(MuJoCo renderer), following the CoM; {LEGEND}.")
        write_report(outp, title=f"ifpc sim {name} ({m1.name})", description=desc, metrics=metrics,
                     figures=figures, notes=notes, checks=checks, faults=[])
    if progress:
        print("\n".join(summary_lines(f"ifpc sim {name}", metrics, checks, outp)))
    return RunResult(name, outp, log, metrics, checks, [])


def _walk_metrics(log, plan, soles, T: float) -> dict:
    """steps, distance, the stance feet's slip and the measured ZMP's margins (module docstring)."""
    t = log["t"]
    support = [str(x) for x in log.columns["support"]]
    fell = bool(log.meta.get("fell"))
    t_end = float(t[-1]) if t.size else 0.0
    done = [s for s in plan.steps if s.t1 <= t_end + 1e-9 and not (fell and s.t1 > log.meta.get("t_fall", math.inf))]
    com_x = log["com_x"]
    planned = float(plan.com.derivs(min(T, plan.duration))[0, 0, 0] - plan.com.derivs(0.0)[0, 0, 0])
    out = {"steps": len(done), "distance": float(com_x[-1] - com_x[0]) if t.size else 0.0, "planned_distance": planned}
    out["distance_ratio"] = out["distance"] / planned if planned > 1e-9 else None
    slip = 0.0
    margins = {"single": math.inf, "double": math.inf}
    for foot in FEET:
        x, y = log[f"{foot[0]}f_x"], log[f"{foot[0]}f_y"]
        on = np.array([ph == "double" or ph == foot for ph in support])
        start = None
        for i in range(t.size):
            if on[i] and start is None:
                start = i
            elif not on[i]:
                start = None
            if start is not None:
                slip = max(slip, float(np.hypot(x[i] - x[start], y[i] - y[start])))
    zx, zy = log["zmp_x"], log["zmp_y"]
    for i in range(t.size):
        ph = support[i]
        polys = [soles[f].corners(np.eye(3), (log[f"{f[0]}f_x"][i] - soles[f].centre[0],
                                               log[f"{f[0]}f_y"][i] - soles[f].centre[1], 0.0))
                 for f in (FEET if ph == "double" else (ph,) if ph in FEET else ())]
        if polys and np.isfinite(zx[i]):
            key = "double" if ph == "double" else "single"
            margins[key] = min(margins[key], float(polygon_margin(convex_hull(np.vstack(polys)), [[zx[i], zy[i]]])[0]))
    out["stance_slip_max"] = slip
    out["zmp_margin_single_min"] = None if math.isinf(margins["single"]) else margins["single"]
    out["zmp_margin_double_min"] = None if math.isinf(margins["double"]) else margins["double"]
    return out


def _plots(log, plan, soles, outp: Path) -> list[str]:
    """walk_top.png (footprints, CoM and ZMP seen from above) and walk_zmp.png (ZMP and CoM against time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t"]
    fig, ax = plt.subplots(figsize=(10, 4))
    for foot, x, y in plan.footprints:
        c = soles[foot].corners(np.eye(3), (x, y, 0.0))
        ax.fill(c[:, 0], c[:, 1], alpha=0.15, color="tab:blue" if foot == "right" else "tab:orange")
    ax.plot(log["zmp_x_ref"], log["zmp_y_ref"], "k--", lw=1, label="desired ZMP")
    ax.plot(log["zmp_x"], log["zmp_y"], "r", lw=0.8, label="measured ZMP")
    ax.plot(log["com_x"], log["com_y"], "g", lw=1.5, label="CoM")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (W)")
    ax.set_ylabel("y [m] (W)")
    ax.legend(loc="upper left")
    ax.set_title("walk, top view: footprints, CoM and ZMP")
    fig.tight_layout()
    fig.savefig(outp / "walk_top.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, a in zip(axes, "xy"):
        ax.plot(t, log[f"zmp_{a}_ref"], "k--", lw=1, label="desired ZMP")
        ax.plot(t, log[f"zmp_{a}"], "r", lw=0.8, label="measured ZMP")
        ax.plot(t, log[f"com_{a}"], "g", lw=1.2, label="CoM")
        ax.set_ylabel(f"{a} [m] (W)")
        ax.legend(loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(outp / "walk_zmp.png", dpi=110)
    plt.close(fig)
    return ["walk_top.png", "walk_zmp.png"]
