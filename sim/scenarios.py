"""Closed-loop scenarios: the motion generator's reference, the IFPC controller and the MuJoCo harness.

    result = run_scenario("paper", out="runs/paper")            # or "talos-one-foot"
    result.metrics["zmp_peak"], result.checks

Each run writes to ``out``: ``log.csv`` (one row per 5 ms control tick), ``metrics.json``,
the figures (paper Figs. 5-10 style), ``report.md`` and, with ``video=True``, ``video.mp4``.

The controller is given what a real robot measures: the simulated joint angles and
rates (encoders) and the base pose and twist of B in S (IMU + kinematics); its
integrated references go only to the joint servos.  Before t = 0 the robot stands
for ``settle`` s with the servos holding the initial posture, so the contact has
reached its static state when the controller starts (the state is set once, before
this settling, and never written after).
"""

from __future__ import annotations

import inspect
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ifpc.sim.harness import Command, Harness, Log
from ifpc.sim.world import FrameError, ServoParams, WorldOptions, build_world

__all__ = ["SIM_SCENARIOS", "SimSpec", "ScenarioError", "InfeasibleReference", "RunResult", "run_scenario",
           "prepare"]

REPO = Path(__file__).resolve().parents[1]


class ScenarioError(ValueError):
    """Bad input for a scenario run (unknown name, missing frames, bad option): one line."""


class InfeasibleReference(ScenarioError):
    """The reference motion fails the runtime's feasibility check (ZMP, f_z or friction)."""


@dataclass(frozen=True)
class SimSpec:
    """How a motion scenario is simulated."""

    name: str
    feet: tuple[str, ...]                  # sole frames (first: the support foot S)
    hands: tuple[str, ...]                 # extremities logged as hand_* (Figs. 5-6)
    swing: str | None                      # swing-foot extremity (logged in S)
    needs: tuple[str, ...]                 # extremities the scenario cannot run without
    planar: bool
    windows: dict = field(default_factory=lambda: {"0-12 s": (0.0, 12.0), "12-18 s": (12.0, 18.0)})
    marks: tuple = ()
    servo: ServoParams = field(default_factory=ServoParams)
    notes: tuple[str, ...] = ()


SIM_SCENARIOS: dict[str, SimSpec] = {
    "paper": SimSpec(
        name="paper", feet=("RF",), hands=("hand",), swing=None, needs=("hand",), planar=True,
        marks=((4.0, "hands start"), (12.0, "CoM at rest")),
        # HRP-2-like rotors behind ~100-200:1 gears; both sides lumped, hence doubled
        servo=ServoParams(bandwidth_hz=20.0, damping_ratio=1.0,
                          armature=(("hip", 1.0), ("knee", 1.0), ("ankle", 1.0), ("chest", 1.0), ("*", 0.4))),
    ),
    "talos-one-foot": SimSpec(
        name="talos-one-foot", feet=("right_sole_link", "left_sole_link"), hands=("right_hand", "left_hand"),
        swing="left_foot", needs=("right_hand", "left_hand", "left_foot"), planar=False,
        marks=((2.0, "single support"), (3.0, "foot up, CoM ellipse"), (4.0, "hands start"), (12.0, "CoM at rest")),
        servo=ServoParams(bandwidth_hz=20.0, damping_ratio=1.0,
                          armature=(("leg_*", 0.5), ("torso_*", 0.5), ("arm_*_[1-4]_joint", 0.2), ("*", 0.1))),
    ),
}


@dataclass
class RunResult:
    name: str
    out: Path | None
    log: Log
    metrics: dict
    checks: list
    figures: list


# ----------------------------------------------------------------------------- setup


def _config_of(model):
    """The RobotConfig a generated folder was derived from (its MANIFEST's config path)."""
    from ifpc.derive.config import load_config

    rel = model.manifest["config"]["file"]
    path = (model.folder / rel).resolve()
    if not path.is_file():
        raise ScenarioError(f"{model.folder}: the robot config {rel} it was derived from is missing")
    return load_config(path)


def prepare(name: str, *, folder=None, mu: float = 1.0, scale: float = 1.0, timestep: float = 0.0005):
    """(spec, generated model, config, motion scenario, world, feasibility report), checked before simulating.

    Raises :class:`ScenarioError` (unknown scenario, missing frames) or
    :class:`InfeasibleReference`.
    """
    from ifpc.runtime import load
    from ifpc.runtime.feasibility import check_motion
    from ifpc.runtime.motion import SCENARIOS, generated_folder, scenario

    if name not in SIM_SCENARIOS or name not in SCENARIOS:
        valid = ", ".join(n for n in SIM_SCENARIOS if n in SCENARIOS)
        raise ScenarioError(f"unknown scenario '{name}' (valid: {valid})")
    spec = SIM_SCENARIOS[name]
    if not (mu > 0 and math.isfinite(mu)):
        raise ScenarioError(f"--mu must be a positive number, got {mu}")
    model = load(Path(folder) if folder is not None else generated_folder(name))
    config = _config_of(model)
    if bool(model.planar) != spec.planar:
        kind = "planar" if spec.planar else "3D"
        raise ScenarioError(f"scenario '{name}' needs a {kind} robot; {model.name} is {'planar' if model.planar else '3D'}")
    missing = [e for e in spec.needs if e not in model.extremity_names]
    if missing:
        raise ScenarioError(f"robot {model.name} has no extremity '{missing[0]}' that scenario '{name}' needs "
                            f"(has: {', '.join(model.extremity_names) or 'none'})")
    if config.sole is None:
        raise ScenarioError(f"{config.path}: no [sole] table (scenario '{name}' needs the sole rectangle)")
    feet = list(spec.feet)
    feet[0] = config.support_frame
    if len(feet) > 1:  # the other feet: frames of the swing extremity
        ext = {e.name: e.frame for e in config.extremities}
        if spec.swing not in ext:
            raise ScenarioError(f"robot {model.name} has no extremity '{spec.swing}' that scenario '{name}' needs")
        feet[1] = ext[spec.swing]
    theta0 = np.array([config.posture.get(n, 0.0) for n in model.joint_names])
    sc = scenario(name, model, config, theta0, scale=scale)
    rep = check_motion(sc, mu=mu)
    if not rep.feasible:
        what = {"zmp_margin": "ZMP outside the support polygon", "fz": "f_z < 0 (contact lost)",
                "friction_margin": f"friction cone exceeded (mu = {mu:g})"}
        worst = rep.worst()
        k = rep.violations()[0]
        v, tv = worst[k]
        raise InfeasibleReference(f"infeasible reference for scenario '{name}': {what[k]} "
                                  f"(margin {v:.4g} {rep.UNITS[k]} at t = {tv:.3f} s); nothing simulated")
    options = WorldOptions(timestep=timestep, mu=mu, feet=tuple(feet), servo=spec.servo)
    try:
        world = build_world(config, model.joint_names, options=options, posture=theta0)
    except FrameError as exc:
        raise ScenarioError(str(exc)) from None
    return spec, model, config, sc, world, rep


# ----------------------------------------------------------------------------- controller adapter


class _ControllerPolicy:
    """Ticks the IFPC controller with the measured state and the motion reference; logs references."""

    def __init__(self, ctrl, sc, world, spec, model, ext_frames):
        self.ctrl, self.sc, self.world, self.spec, self.model = ctrl, sc, world, spec, model
        self.ext_frames = ext_frames
        self.prev_theta_ref = None
        self.prev_dref = None
        self.dt = sc.dt
        self.joints = {"t": [], "theta": [], "theta_ref": []}
        params = inspect.signature(ctrl.tick).parameters
        self._kw = set(params)

    def __call__(self, t, s):
        sc = self.sc
        tt = min(t, sc.duration + 0.999)
        ref = sc.sample(tt)
        st = s.state
        kwargs = {}
        if "base_pose" in self._kw:
            kwargs["base_pose"] = st.base_pose
        if "base_twist" in self._kw:
            kwargs["base_twist"] = st.base_twist
        if "t" in self._kw:
            kwargs["t"] = t
        out = self.ctrl.tick(st.theta, st.dtheta, ref, **kwargs)
        theta_ref, dtheta_ref, Q_des, status = _unpack(out, self.model.nj)
        if Q_des is None:
            Q_des = ref.Q_RF
        row = _ref_row(ref, Q_des, self.world.planar)
        row["status"] = status
        row["phase"] = ref.phase
        _extremity_rows(row, ref, s, self.spec, self.world.planar)
        # reference continuity (a jump at the double -> single switch would show here)
        if self.prev_theta_ref is not None:
            step = (theta_ref - self.prev_theta_ref) / self.dt
            row["dtheta_ref_max"] = float(np.max(np.abs(step)))
            if self.prev_dref is not None:
                row["ddtheta_ref_max"] = float(np.max(np.abs(step - self.prev_dref)) / self.dt)
            self.prev_dref = step
        self.prev_theta_ref = np.asarray(theta_ref, float).copy()
        self.joints["t"].append(t)
        self.joints["theta"].append(st.theta.copy())
        self.joints["theta_ref"].append(self.prev_theta_ref)
        return Command(np.asarray(theta_ref, float), None if dtheta_ref is None else np.asarray(dtheta_ref, float),
                       row=row)


def _unpack(out, nj):
    """(theta_ref, dtheta_ref or None, Q_RF desired or None, status) from the controller's tick result."""
    def get(obj, *names):
        for n in names:
            if isinstance(obj, dict) and n in obj:
                return obj[n]
            if hasattr(obj, n):
                return getattr(obj, n)
        return None

    if isinstance(out, tuple) and not hasattr(out, "_fields"):
        # (ddtheta_ref, theta_ref, Q_RF desired, status)
        dd, th, q, stt = (list(out) + [None] * 4)[:4]
        return np.asarray(th, float), None, None if q is None else np.asarray(q, float), _status(stt)
    th = get(out, "theta_ref")
    dth = get(out, "dtheta_ref")
    q = get(out, "Q_RF_ref", "Q_RF_des", "Q_RF_desired", "Q_RF", "q_rf")
    stt = get(out, "status")
    return (np.asarray(th, float), None if dth is None else np.asarray(dth, float),
            None if q is None else np.asarray(q, float), _status(stt))


def _status(stt):
    if stt is None:
        return "ok"
    if isinstance(stt, (int, np.integer)):
        return int(stt)
    name = getattr(stt, "name", None)
    return name if name is not None else str(stt)


def _ref_row(ref, Q, planar):
    row = {"com_x_ref": ref.com[0], "com_z_ref": ref.com[2]}
    Q = np.asarray(Q, float)
    if planar:
        row.update(fx_ref=Q[0], fz_ref=Q[1], ty_ref=Q[2])
        row["zmp_x_ref"] = -Q[2] / Q[1] if Q[1] > 0 else math.nan
    else:
        row["com_y_ref"] = ref.com[1]
        row.update(fx_ref=Q[0], fy_ref=Q[1], fz_ref=Q[2], tx_ref=Q[3], ty_ref=Q[4], tz_ref=Q[5])
        row["zmp_x_ref"] = -Q[4] / Q[2] if Q[2] > 0 else math.nan
        row["zmp_y_ref"] = Q[3] / Q[2] if Q[2] > 0 else math.nan
    return row


def _extremity_rows(row, ref, s, spec, planar):
    axes = ("x", "z") if planar else ("x", "y", "z")
    idx = {"x": 0, "y": 1, "z": 2}
    for k, h in enumerate(spec.hands):
        e = ref.extremities.get(h)
        if e is None or h not in s.frames_B:
            continue
        pref = "hand" if len(spec.hands) == 1 else h
        T = s.frames_B[h]
        for a in axes:
            row[f"{pref}_{a}_ref"] = e.pos[idx[a]]
            row[f"{pref}_{a}"] = T[idx[a], 3]
        row[f"{pref}_vz_ref"] = e.vel[2]
        row[f"{pref}_vz"] = s.vel_B[h][2]
        if k == 0 and pref != "hand":  # the generic hand_* columns follow the first hand
            for a in axes:
                row[f"hand_{a}_ref"] = row[f"{pref}_{a}_ref"]
                row[f"hand_{a}"] = row[f"{pref}_{a}"]
    if spec.swing and spec.swing in ref.extremities and spec.swing in s.frames_S:
        e = ref.extremities[spec.swing]
        T = s.frames_S[spec.swing] if e.frame == "S" else s.frames_B[spec.swing]
        for a in ("x", "y", "z"):
            row[f"{spec.swing}_{a}_ref"] = e.pos[idx[a]]
            row[f"{spec.swing}_{a}"] = T[idx[a], 3]
        row[f"{spec.swing}_err"] = float(np.linalg.norm(T[:3, 3] - e.pos))


def _make_controller(model, sc, theta_meas, s0):
    from ifpc.runtime.controller import Controller

    ctrl = Controller(model.folder, sc.dt)
    params = inspect.signature(ctrl.reset).parameters
    kwargs = {}
    if "base_pose" in params:
        kwargs["base_pose"] = s0.state.base_pose
    if "scenario" in params:
        kwargs["scenario"] = sc
    if "dtheta" in params:
        kwargs["dtheta"] = s0.state.dtheta
    if len(params) == 0:
        ctrl.reset()
    else:
        ctrl.reset(theta_meas, **kwargs)
    return ctrl


# ----------------------------------------------------------------------------- run


def run_scenario(name: str, out=None, *, duration: float | None = None, folder=None, mu: float = 1.0,
                 scale: float = 1.0, video: bool = False, progress: bool = True, settle: float = 0.5,
                 timestep: float = 0.0005, controller_factory=None, write: bool = True) -> RunResult:
    """Run one scenario closed loop and write its outputs to ``out`` (see the module docstring)."""
    from ifpc.sim.metrics import compute_metrics, convergence_time
    from ifpc.sim.report import plot_all, summary_lines, write_report

    wall0 = time.perf_counter()
    spec, model, config, sc, world, feas = prepare(name, folder=folder, mu=mu, scale=scale, timestep=timestep)
    T = sc.duration if duration is None else float(duration)
    if not (T > 0 and math.isfinite(T)):
        raise ScenarioError(f"--duration must be a positive number, got {duration}")
    T = min(T, sc.duration)
    recorder = None
    if video:
        from ifpc.sim.video import VideoRecorder
        recorder = VideoRecorder(world, Path(out) / "video.mp4", control_dt=sc.dt)  # fails early and clearly
    ext_frames = {e.name: e.frame for e in config.extremities}
    h = Harness(world, control_dt=sc.dt, frames=ext_frames)
    h.reset(sc.theta0)
    if settle > 0:  # stand with the servos holding the posture: the contact reaches its static state
        from ifpc.sim.harness import posture_hold
        h.run(posture_hold(sc.theta0), settle, stop_on_fall=True)
    s0 = h.sample()
    factory = controller_factory or _make_controller
    ctrl = factory(model, sc, s0.state.theta.copy(), s0)
    ctrl_policy = _ControllerPolicy(ctrl, sc, world, spec, model, ext_frames)
    policy = ctrl_policy
    if recorder is not None:
        def policy(t, s):
            recorder.maybe_capture(t)
            return ctrl_policy(t, s)

    log = h.run(policy, T, progress=f"ifpc sim {name}" if progress else False)
    if recorder is not None:
        recorder.close()

    # metrics
    from ifpc.runtime.feasibility import support_polygon
    phases = sorted(set(p for p in log.columns.get("phase", []) if isinstance(p, str))) or ["single"]
    polygons = {ph: support_polygon(sc, ph) for ph in phases}
    windows = {k: (a, b) for k, (a, b) in spec.windows.items() if a < T}
    extra = {}
    exts = []
    if spec.hands:
        exts.append("hand")
        tt = log["t"]
        err = np.hypot(log["hand_x"] - log["hand_x_ref"], log["hand_z"] - log["hand_z_ref"])
        tc = convergence_time(tt, err, 0.01, 4.0) if T > 4.0 else None
        extra["hand_converged_t"] = tc
        extra["hand_convergence_after_4s"] = None if tc is None else tc - 4.0
        if T > 6.0:
            sel = tt >= 6.0
            extra["hand_err_max_after_6s"] = float(np.max(err[sel]))
    if spec.swing:
        exts.append(spec.swing)
        key = f"{spec.swing}_err"
        if key in log:
            tt = log["t"]
            e = log[key]
            extra[f"{spec.swing}_err_max"] = float(np.nanmax(e))
            sel = tt >= 3.5
            if sel.any():
                extra[f"{spec.swing}_err_max_after_3.5s"] = float(np.nanmax(e[sel]))
    if "dtheta_ref_max" in log:
        extra["dtheta_ref_max"] = float(np.nanmax(log["dtheta_ref_max"]))
        if "ddtheta_ref_max" in log:
            extra["ddtheta_ref_max"] = float(np.nanmax(log["ddtheta_ref_max"]))
        switch = [t0 for t0, ph in sc.phases[1:]]
        for ts in switch:
            if ts < T:
                tt = log["t"]
                near = np.abs(tt - ts) <= 0.05
                away = (np.abs(tt - ts) > 0.05) & (np.abs(tt - ts) <= 0.5)
                extra["switch_t"] = ts
                extra["switch_dtheta_ref_max_near"] = float(np.nanmax(log["dtheta_ref_max"][near]))
                extra["switch_dtheta_ref_max_around"] = float(np.nanmax(log["dtheta_ref_max"][away]))
                if "ddtheta_ref_max" in log:
                    extra["switch_ddtheta_ref_max_near"] = float(np.nanmax(log["ddtheta_ref_max"][near]))
                    extra["switch_ddtheta_ref_max_around"] = float(np.nanmax(log["ddtheta_ref_max"][away]))
    extra["feasibility_peak_zmp_ref"] = feas.peak_zmp()[0]
    extra["settle"] = settle
    extra["timestep"] = world.model.opt.timestep
    extra["control_dt"] = sc.dt
    extra["mu"] = mu
    extra["scale"] = scale
    status = log.columns.get("status", [])
    extra["status_not_ok"] = int(sum(1 for x in status if str(x).lower() not in ("ok", "0", "0.0")))
    metrics = compute_metrics(log, windows=windows, polygons=polygons, planar=world.planar,
                              extremities=exts, extra=extra)
    metrics["scenario"] = name
    metrics["robot"] = model.name
    metrics["total_wall_time"] = time.perf_counter() - wall0
    checks = evaluate(name, metrics, T)

    figures = []
    outp = None
    if write and out is not None:
        outp = Path(out)
        outp.mkdir(parents=True, exist_ok=True)
        log.write_csv(outp / "log.csv")
        j = ctrl_policy.joints
        np.savez_compressed(outp / "joints.npz", t=np.array(j["t"]), theta=np.array(j["theta"]),
                            theta_ref=np.array(j["theta_ref"]), joint_names=np.array(model.joint_names))
        sole = (config.sole.x_front, config.sole.x_back, config.sole.y_left, config.sole.y_right)
        figures = plot_all(log, outp, hands=("hand",) if len(spec.hands) == 1 else spec.hands, sole=sole,
                           polygons=polygons, marks=[m for m in spec.marks if m[0] < T], planar=world.planar,
                           swing=spec.swing)
        metrics["checks"] = [{"name": n, "pass": ok, "value": v} for n, ok, v in checks]
        (outp / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
        write_report(outp, title=f"ifpc sim {name} ({model.name})", description=_description(sc, spec, T, world),
                     metrics=metrics, figures=figures, notes=notes(name, metrics), checks=checks)
    if progress:
        print("\n".join(summary_lines(f"ifpc sim {name}", metrics, checks, outp)))
    return RunResult(name, outp, log, metrics, checks, figures)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _description(sc, spec, T, world) -> str:
    return (f"{sc.description}. Simulated {T:g} s of {sc.duration:g} s; MuJoCo {world.model.opt.timestep * 1000:g} ms "
            f"physics, controller every {sc.dt * 1000:g} ms writing joint angle references to stiff position "
            f"servos ({spec.servo.bandwidth_hz:g} Hz); friction mu = {world.options.mu:g}; measured wrench from "
            f"the contact forces (red) and the ankle F/T sensor (blue).")


def evaluate(name: str, m: dict, T: float) -> list[tuple[str, bool, str]]:
    """The pass/fail checks of the issue for a run of ``T`` s."""
    checks = []
    checks.append(("did not fall", not m["fell"], f"fell = {m['fell']}"))
    tilt = m["foot_tilt_max_deg"]["value"] or 0.0
    slip = m["foot_slip_max"]["value"] or 0.0
    marg = (m.get("zmp_margin_min") or {}).get("value")
    if name == "paper":
        checks.append(("foot flat: tilt < 0.5 deg", tilt < 0.5, f"{tilt:.3f} deg"))
        checks.append(("no slip: < 1 mm", slip < 1e-3, f"{slip * 1000:.3f} mm"))
        checks.append(("ZMP inside the foot, margin >= 2 cm", marg is not None and marg >= 0.02,
                       "-" if marg is None else f"{marg * 100:.2f} cm"))
        if T > 6.0:
            tc = m.get("hand_convergence_after_4s")
            checks.append(("hands on their circle within 2 s of t = 4 s (error < 1 cm)",
                           tc is not None and tc <= 2.0, "never" if tc is None else f"{tc:.2f} s"))
    elif name == "talos-one-foot":
        checks.append(("support foot tilt < 1 deg", tilt < 1.0, f"{tilt:.3f} deg"))
        checks.append(("ZMP inside the support polygon with a margin (>= 1 cm)", marg is not None and marg >= 0.01,
                       "-" if marg is None else f"{marg * 100:.2f} cm"))
        if m.get("switch_dtheta_ref_max_near") is not None:
            near, around = m["switch_dtheta_ref_max_near"], m["switch_dtheta_ref_max_around"]
            ok = near <= 2.0 * around + 0.05
            checks.append(("no jump in joint references at the double -> single switch", ok,
                           f"max |dtheta_ref| {near:.3f} rad/s within 50 ms vs {around:.3f} rad/s around"))
        e = m.get("left_foot_err_max_after_3.5s")
        if e is not None:
            checks.append(("lifted foot within 1 cm of its reference (t >= 3.5 s)", e <= 0.01, f"{e * 100:.2f} cm"))
    return checks


def notes(name: str, m: dict) -> list[str]:
    out = []
    pr = (m.get("zmp_peak_ref") or {}).get("value")
    pk = (m.get("zmp_peak") or {}).get("value")
    if name == "paper" and pr is not None:
        out.append(
            f"Peak desired |ZMP - RF| {pr * 100:.2f} cm, measured {pk * 100:.2f} cm, against the paper's 3.5 cm (Fig. 10). "
            "With L_G = 0 the desired ZMP is x_zmp = x_G - z_G ddx_G / (g + ddz_G). For eq. 21's CoM ellipse "
            "(x_G = 0.025 sin(pi t), z amplitude 5 cm, T = 2 s) at z_G ~ 0.81 m this is about "
            "0.025 (1 + 0.81 pi^2 / 9.81) ~ 4.5 cm at full amplitude (up to ~4.7 cm with the ddz_G term), "
            "so this reference cannot give the paper's 3.5 cm: the paper's robot presumably did not move its CoM "
            "with the full amplitude of eq. 21 (or at another height); the paper does not say which.")
    if name == "talos-one-foot":
        out.append("The desired ZMP is that of the total ground wrench (both feet in double support, 0-2 s).")
    return out
