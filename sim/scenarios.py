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

Faults (:mod:`ifpc.sim.faults`, ``faults=Faults(...)``): pushes on the base body, mass and CoM
errors of the simulated robot, encoder noise and a measurement delay between the sensors and
the controller. A fault run adds columns at the end of log.csv (``push_fx``, ``push_fy``,
``push_fz``: the push force of the last physics step before the tick, N, no ``push_fy`` when
planar; ``sensed_theta_err``: max |theta given to the controller - true theta|, rad) and
records its settings in metrics.json (``faults``) and report.md. A run that falls stops there and still writes
everything (metrics.json: ``fell``, ``t_fall``). :func:`simulate` is the run alone, with the
controller (``controller="ifpc"``) or the servos holding the initial posture (``"hold"``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ifpc.manifest import Manifest
from ifpc.runtime.references import controller_reference
from ifpc.sim.faults import Faults, PushSchedule, Sensors
from ifpc.sim.harness import Command, Harness, Log, posture_hold
from ifpc.sim.world import FrameError, ServoParams, WorldOptions, build_world

__all__ = ["SIM_SCENARIOS", "SimSpec", "ScenarioError", "InfeasibleReference", "RunResult", "run_scenario",
           "prepare", "simulate", "Trial", "CONTROLLERS"]

#: what drives the servos: the IFPC controller, or the servos alone holding the initial posture
CONTROLLERS = ("ifpc", "hold")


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
    settle: float = 0.5                    # s standing with the servos holding the posture before t = 0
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
        settle=2.0,  # the left sole starts 0.3 mm above the floor: let the lateral sway of the drop die out
        servo=ServoParams(bandwidth_hz=20.0, damping_ratio=1.0,
                          armature=(("leg_*", 0.5), ("torso_*", 0.5), ("arm_*_[1-4]_joint", 0.2), ("*", 0.1))),
    ),
}


@dataclass
class Trial:
    """One simulated run (:func:`simulate`): its pieces and its log (``log.meta``: fell, t_fall, ...)."""

    spec: SimSpec
    model: object
    config: object
    sc: object
    world: object
    feas: object
    log: Log
    duration: float
    settle: float
    faults: Faults
    policy: object            # the _ControllerPolicy (None for controller="hold")
    recorder: object = None   # the VideoRecorder (with video_path)


@dataclass
class RunResult:
    name: str
    out: Path | None
    log: Log
    metrics: dict
    checks: list
    figures: list


# ----------------------------------------------------------------------------- setup


def _manifest(model) -> Manifest:
    """The typed manifest of a loaded generated folder."""
    m = model.manifest
    return m if isinstance(m, Manifest) else Manifest.load(model.folder)


def _config_of(model):
    """The RobotConfig a generated folder was derived from (its manifest's config path)."""
    from ifpc.derive.config import load_config

    m = _manifest(model)
    if not m.config_path.is_file():
        raise ScenarioError(f"{model.folder}: the robot config {m.config_file} it was derived from is missing")
    return load_config(m.config_path)


def prepare(name: str, *, folder=None, mu: float = 1.0, scale: float = 1.0, timestep: float = 0.0005,
            world_options: dict | None = None, posture: dict | None = None, faults: Faults | None = None):
    """(spec, generated model, config, motion scenario, world, feasibility report), checked before simulating.
    ``faults``: its mass and CoM errors go into the simulated robot (the generated model is unchanged).

    Raises :class:`ScenarioError` (unknown scenario, missing frames) or
    :class:`InfeasibleReference`.
    """
    from ifpc.runtime import load
    from ifpc.runtime.feasibility import check_motion
    from ifpc.runtime.planning import SCENARIOS, generated_folder, scenario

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
    unknown = sorted(set(posture or {}) - set(model.joint_names))
    if unknown:
        raise ScenarioError(f"posture override: no joint '{unknown[0]}' in {model.name}")
    theta0 = np.array([{**config.posture, **(posture or {})}.get(n, 0.0) for n in model.joint_names])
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
    faults = faults or Faults()
    options = WorldOptions(**{**dict(timestep=timestep, mu=mu, feet=tuple(feet), servo=spec.servo,
                                     mass_error=faults.mass_error, com_error=faults.com_error),
                              **(world_options or {})})
    try:
        world = build_world(config, model.joint_names, options=options, posture=theta0)
    except FrameError as exc:
        raise ScenarioError(str(exc)) from None
    return spec, model, config, sc, world, rep


# ----------------------------------------------------------------------------- controller adapter


class _ControllerPolicy:
    """Ticks the IFPC controller with the measured state and the motion reference; logs references.

    The motion sample becomes the controller's Reference through ``ifpc.runtime.references.controller_reference``
    with what the robot measures: the swing foot's S-frame reference is moved into B with the measured base
    pose and twist (paper section 3.1: ^B xi = xi - xi_B, the hip pose from the sensors) and the base
    acceleration estimated from the measured twist.
    """

    def __init__(self, ctrl, sc, world, spec, model, refs, sensors=None):
        self.ctrl, self.sc, self.world, self.spec, self.model = ctrl, sc, world, spec, model
        self.refs = refs
        self.sensors = sensors      # faults.Sensors (noise, delay) between the measurement and the controller
        self.sensed_err = []        # per tick: max |theta given - true theta| (with sensors)
        self.prev_theta_ref = None
        self.prev_dref = None
        self.prev_twist = None
        self.first_error = None
        self.base_acc_ff = True
        self.dt = sc.dt
        self.joints = {"t": [], "theta": [], "theta_ref": []}

    def __call__(self, t, s):
        k = min(int(round(t / self.dt)), len(self.refs) - 1)
        ref = self.refs[k]
        st = s.state
        if self.sensors is not None:
            st = self.sensors(st)
            self.sensed_err.append(float(np.max(np.abs(st.theta - s.state.theta))))
        # the base acceleration, for the swing foot's S-frame reference: the measured base twist (velocity of
        # B's origin ; angular velocity, S axes) differenced over one tick
        base_acc = None
        if self.prev_twist is not None and self.base_acc_ff:
            base_acc = (st.base_twist - self.prev_twist) / self.dt
        self.prev_twist = st.base_twist.copy()
        cref = controller_reference(ref, self.model, st.theta, st.dtheta, base_pose=st.base_pose,
                                    base_twist=st.base_twist, base_acc=base_acc)
        res = self.ctrl.tick(st.theta, st.dtheta, cref, base_pose=st.base_pose)
        theta_ref, dtheta_ref = res.theta_ref, res.dtheta_ref
        if not res.ok:  # the controller kept its last references: hold them (no rate)
            dtheta_ref = np.zeros_like(dtheta_ref)
            if self.first_error is None:
                self.first_error = (t, res.status.name)
        row = _ref_row(ref, ref.Q_RF, self.world.planar)
        _cmd_row(row, res.wrench, self.world.planar)
        row["status"] = res.status.name
        row["flags"] = int(res.flags)
        for k, name in enumerate(self.ctrl.extremity_names):  # the controller's own pose errors (in B)
            row[f"ctrl_err_{name}"] = float(np.linalg.norm(res.ext_err[k][:2 if self.world.planar else 3]))
        row["ctrl_base_err"] = float(np.linalg.norm(res.base_err[:2 if self.world.planar else 3]))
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
        self.joints["theta"].append(s.state.theta.copy())
        self.joints["theta_ref"].append(self.prev_theta_ref)
        return Command(theta_ref, dtheta_ref, row=row)


def _cmd_row(row, W, planar):
    W = np.asarray(W, float)
    if planar:
        row.update(fx_cmd=W[0], fz_cmd=W[1], ty_cmd=W[2])
    else:
        row.update(fx_cmd=W[0], fy_cmd=W[1], fz_cmd=W[2], tx_cmd=W[3], ty_cmd=W[4], tz_cmd=W[5])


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


def _make_controller(model, sc, s0):
    """The IFPC controller of the generated folder, its references starting at the angles the
    servos hold (``s0.theta_servo``; the measured ``s0.state.theta`` differ by the servos'
    deflection under load, and starting the integrated references there would step the servo
    targets: a ~250 N fz transient on the first tick of ``paper``)."""
    from ifpc.runtime.controller import Controller

    ctrl = Controller(model.folder, sc.dt)
    ctrl.reset(s0.theta_servo, np.zeros_like(s0.theta_servo))
    return ctrl


# ----------------------------------------------------------------------------- run


def _check_faults(name: str, faults: Faults, T: float, planar: bool) -> None:
    """A fault that would be silently ignored is a ScenarioError (one line)."""
    for p in faults.pushes:
        if planar and p.force[1] != 0:
            raise ScenarioError(f"--push {p}: scenario '{name}' is planar (x-z): FY must be 0")
        if p.t >= T:
            raise ScenarioError(f"--push {p}: starts at t = {p.t:g} s, at or after the end of the run ({T:g} s)")


def simulate(name: str, *, duration: float | None = None, folder=None, mu: float = 1.0, scale: float = 1.0,
             settle: float | None = None, timestep: float = 0.0005, controller: str = "ifpc",
             faults: Faults | None = None, controller_factory=None, world_options: dict | None = None,
             servo_interp: str = "accel", posture: dict | None = None, video_path=None,
             progress: bool | str = False) -> Trial:
    """Settle, then run scenario ``name`` for ``duration`` s (default: all of it) with ``controller``
    ("ifpc": the IFPC controller on the measured state; "hold": the servos holding the initial
    posture, reading no measurement) under ``faults``; stops early on a fall. No file is written
    except ``video_path`` (an MP4 of the run)."""
    if controller not in CONTROLLERS:
        raise ScenarioError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    faults = faults or Faults()
    spec, model, config, sc, world, feas = prepare(name, folder=folder, mu=mu, scale=scale, timestep=timestep,
                                                   world_options=world_options, posture=posture, faults=faults)
    T = sc.duration if duration is None else float(duration)
    if not (T > 0 and math.isfinite(T)):
        raise ScenarioError(f"--duration must be a positive number, got {duration}")
    if T > sc.duration * (1 + 1e-12):
        raise ScenarioError(f"--duration {T:g} s is longer than scenario {name} ({sc.duration:g} s); give at most {sc.duration:g}")
    _check_faults(name, faults, T, world.planar)
    recorder = None
    if video_path is not None:
        from ifpc.sim.video import VideoRecorder
        recorder = VideoRecorder(world, video_path, control_dt=sc.dt)  # fails early and clearly
    ext_frames = {e.name: e.frame for e in config.extremities}
    h = Harness(world, control_dt=sc.dt, frames=ext_frames, servo_interp=servo_interp)
    h.reset(sc.theta0)
    settle = spec.settle if settle is None else float(settle)
    if settle > 0:  # stand with the servos holding the posture: the contact reaches its static state
        h.run(posture_hold(sc.theta0), settle, stop_on_fall=True)
    pushes = None
    if faults.pushes:
        pushes = h.pushes = PushSchedule(faults.pushes, world.base_body, t0=h.time, timestep=world.model.opt.timestep)
    refs = sc.sample_many(np.arange(int(round(T / sc.dt)) + 1) * sc.dt)
    ctrl_policy = None
    if controller == "ifpc":
        s0 = h.sample()  # the state at t = 0, with the servo targets
        ctrl = (controller_factory or _make_controller)(model, sc, s0)
        sensors = Sensors(sc.dt, noise=faults.noise, delay=faults.delay, seed=faults.seed) if faults.sensing else None
        policy = ctrl_policy = _ControllerPolicy(ctrl, sc, world, spec, model, refs, sensors)
    else:
        policy = posture_hold(sc.theta0)
    if recorder is not None:
        inner = policy

        def policy(t, s):
            k = min(int(round(t / sc.dt)), len(refs) - 1)
            recorder.maybe_capture(t, s, zmp_ref=refs[k].zmp)
            return inner(t, s)

    try:
        log = h.run(policy, T, progress=progress)
    finally:
        if recorder is not None:
            recorder.close()
    # fault columns, at the end of the log
    if pushes is not None:
        f = np.array([pushes.last_step_force(t) for t in log.columns["t"]])
        for i, a in enumerate("xyz"):
            if a != "y" or not world.planar:
                log.columns[f"push_f{a}"] = f[:, i].tolist()
    if ctrl_policy is not None and ctrl_policy.sensors is not None:
        log.columns["sensed_theta_err"] = ctrl_policy.sensed_err
    return Trial(spec, model, config, sc, world, feas, log, T, settle, faults, ctrl_policy, recorder)


def run_scenario(name: str, out=None, *, duration: float | None = None, folder=None, mu: float = 1.0,
                 scale: float = 1.0, video: bool = False, progress: bool = True, settle: float | None = None,
                 timestep: float = 0.0005, controller_factory=None, write: bool = True,
                 world_options: dict | None = None, servo_interp: str = "accel",
                 posture: dict | None = None, faults: Faults | None = None) -> RunResult:
    """Run one scenario closed loop and write its outputs to ``out`` (see the module docstring)."""
    from ifpc.sim.metrics import compute_metrics
    from ifpc.sim.report import plot_all, summary_lines, write_report

    wall0 = time.perf_counter()
    trial = simulate(name, duration=duration, folder=folder, mu=mu, scale=scale, settle=settle, timestep=timestep,
                     faults=faults, controller_factory=controller_factory, world_options=world_options,
                     servo_interp=servo_interp, posture=posture,
                     video_path=Path(out) / "video.mp4" if video else None,
                     progress=f"ifpc sim {name}" if progress else False)
    spec, model, config, sc, world, log, T = trial.spec, trial.model, trial.config, trial.sc, trial.world, trial.log, trial.duration
    ctrl_policy = trial.policy

    # metrics
    from ifpc.runtime.feasibility import support_polygon
    phases = sorted(set(p for p in log.columns.get("phase", []) if isinstance(p, str))) or ["single"]
    polygons = {ph: support_polygon(sc, ph) for ph in phases}
    windows = {k: (a, b) for k, (a, b) in spec.windows.items() if a < T}
    extra = _extra_metrics(log, sc, spec, T)
    extra["controller_error_t"] = None if ctrl_policy.first_error is None else ctrl_policy.first_error[0]
    extra["controller_error"] = None if ctrl_policy.first_error is None else ctrl_policy.first_error[1]
    extra["feasibility_peak_zmp_ref"] = trial.feas.peak_zmp()[0]
    extra["settle"] = trial.settle
    extra["timestep"] = world.model.opt.timestep
    extra["control_dt"] = sc.dt
    extra["mu"] = mu
    extra["scale"] = scale
    status = log.columns.get("status", [])
    extra["status_not_ok"] = int(sum(1 for x in status if str(x).lower() not in ("ok", "0", "0.0")))
    extra["faults"] = trial.faults.as_dict()
    metrics = compute_metrics(log, windows=windows, polygons=polygons, planar=world.planar,
                              extremities=["hand"] * bool(spec.hands) + [spec.swing] * bool(spec.swing), extra=extra)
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
        figures = plot_all(log, outp, hands=("hand",) if len(spec.hands) == 1 else spec.hands, sole=config.sole,
                           polygons=polygons, marks=[m for m in spec.marks if m[0] < T], planar=world.planar,
                           swing=spec.swing)
        metrics["checks"] = [{"name": n, "pass": ok, "value": v} for n, ok, v in checks]
        (outp / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
        extra_notes = []
        if trial.recorder is not None:
            from ifpc.sim.video import LEGEND
            rec = trial.recorder
            extra_notes.append(f"[video.mp4](video.mp4): {rec.frames} frames at {rec.fps} fps, offscreen "
                               f"(MuJoCo renderer), side view following the CoM; {LEGEND}.")
        write_report(outp, title=f"ifpc sim {name} ({model.name})", description=_description(sc, spec, T, world, metrics.get("t_fall")),
                     metrics=metrics, figures=figures, notes=notes(name, metrics) + extra_notes, checks=checks,
                     faults=trial.faults.lines())
    if progress:
        print("\n".join(summary_lines(f"ifpc sim {name}", metrics, checks, outp)))
    return RunResult(name, outp, log, metrics, checks, figures)


def _extra_metrics(log, sc, spec, T) -> dict:
    """Hand convergence, swing-foot error and reference continuity, over the part of the run that was
    simulated (a run that fell stops early: a window it never reached gives None)."""
    from ifpc.sim.metrics import convergence_time

    tt = log["t"]
    t_end = float(tt[-1]) if tt.size else 0.0
    extra = {}
    if spec.hands:
        err = np.hypot(log["hand_x"] - log["hand_x_ref"], log["hand_z"] - log["hand_z_ref"])
        tc = convergence_time(tt, err, 0.01, 4.0) if T > 4.0 else None
        extra["hand_converged_t"] = tc
        extra["hand_convergence_after_4s"] = None if tc is None else tc - 4.0
        if T > 6.0:
            extra["hand_err_max_after_6s"] = _nanmax(err[tt >= 6.0])
    if spec.swing and f"{spec.swing}_err" in log:
        e = log[f"{spec.swing}_err"]
        extra[f"{spec.swing}_err_max"] = _nanmax(e)
        if t_end >= 3.5:
            extra[f"{spec.swing}_err_max_after_3.5s"] = _nanmax(e[tt >= 3.5])
    if "dtheta_ref_max" in log:
        extra["dtheta_ref_max"] = _nanmax(log["dtheta_ref_max"])
        if "ddtheta_ref_max" in log:
            extra["ddtheta_ref_max"] = _nanmax(log["ddtheta_ref_max"])
        for ts in [t0 for t0, ph in sc.phases[1:]]:
            if ts < T:
                near = np.abs(tt - ts) <= 0.05
                away = (np.abs(tt - ts) > 0.05) & (np.abs(tt - ts) <= 0.5)
                extra["switch_t"] = ts
                for name in ("dtheta_ref_max", "ddtheta_ref_max"):
                    if name in log:
                        extra[f"switch_{name}_near"] = _nanmax(log[name][near])
                        extra[f"switch_{name}_around"] = _nanmax(log[name][away])
    return extra


def _nanmax(x) -> float | None:
    """max over the finite values of x (None when there are none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else None


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _description(sc, spec, T, world, t_fall=None) -> str:
    ran = "" if t_fall is None else f", stopped by the fall at t = {t_fall:.3f} s"
    return (f"{sc.description}. Simulated {T:g} s of {sc.duration:g} s{ran}; MuJoCo {world.model.opt.timestep * 1000:g} ms "
            f"physics, controller every {sc.dt * 1000:g} ms writing joint angle references to stiff position "
            f"servos ({spec.servo.bandwidth_hz:g} Hz); friction mu = {world.options.mu:g}; measured wrench from "
            f"the contact forces (red) and the ankle F/T sensor (blue).")


def evaluate(name: str, m: dict, T: float) -> list[tuple[str, bool, str]]:
    """The pass/fail checks of the issue for a run of ``T`` s."""
    checks = []
    checks.append(("did not fall", not m["fell"], f"fell = {m['fell']}"))
    err_t = m.get("controller_error_t")
    checks.append(("controller status OK or DAMPED throughout", err_t is None,
                   "yes" if err_t is None else f"{m.get('controller_error')} from t = {err_t:.3f} s (references frozen)"))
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
        checks.append(("support foot does not slip: < 1 mm", slip < 1e-3, f"{slip * 1000:.3f} mm"))
        checks.append(("ZMP inside the support polygon with a margin (>= 1 cm)", marg is not None and marg >= 0.01,
                       "-" if marg is None else f"{marg * 100:.2f} cm"))
        near, around = m.get("switch_dtheta_ref_max_near"), m.get("switch_dtheta_ref_max_around")
        if near is not None and around is not None:
            ok = near <= 2.0 * around + 0.05
            checks.append(("no jump in joint references at the double -> single switch", ok,
                           f"max |dtheta_ref| {near:.3f} rad/s within 50 ms vs {around:.3f} rad/s around"))
        e = m.get("left_foot_err_max_after_3.5s")
        if e is not None:
            checks.append(("lifted foot within 1 cm of its reference (t >= 3.5 s)", e <= 0.01, f"{e * 100:.2f} cm"))
    return checks


def notes(name: str, m: dict) -> list[str]:
    """The report's notes; every figure through ``_f``: a run that fell early has None (or NaN) ones."""
    from ifpc.sim.report import _f

    out = []
    if m.get("fell"):
        out.append(f"The robot fell at t = {_f(m.get('t_fall'), '{:.3f}')} s (CoM below 60 % of its initial height "
                   "or base tilt over 45 deg); the run stopped there and every figure covers 0 to the fall.")
    pr = (m.get("zmp_peak_ref") or {}).get("value")
    pk = (m.get("zmp_peak") or {}).get("value")
    if name == "paper" and pr is not None:
        out.append(
            f"Peak desired |ZMP - RF| {_f(pr * 100, '{:.2f}')} cm, measured {_f(None if pk is None else pk * 100, '{:.2f}')} cm, "
            "against the paper's 3.5 cm (Fig. 10). "
            "With L_G = 0 the desired ZMP is x_zmp = x_G - z_G ddx_G / (g + ddz_G). For eq. 21's CoM motion "
            "(x_G - x_G(0) = 0.025 sin(pi t), z amplitude 5 cm, T = 2 s) at z_G ~ 0.71-0.81 m this swings "
            "0.025 (1 + z_G pi^2 / 9.81) ~ 4.3-4.5 cm about the initial CoM (a few mm from RF), up to ~4.7 cm "
            "with the ddz_G term: this reference cannot give the paper's 3.5 cm. The paper's robot presumably moved "
            "its CoM with less than eq. 21's amplitude (or lower); the paper does not say.")
        tr = m.get("tracking", {})
        if all(k in tr and "0-12 s" in tr[k] and "12-18 s" in tr[k] for k in ("fx", "fz", "ty")):
            rms = {k: " / ".join(_f(tr[k][w]["rms"], "{:.2f}") for w in ("0-12 s", "12-18 s")) for k in ("fx", "fz", "ty")}
            out.append(
                f"Ground wrench, RMS(measured - desired) over 0-12 s / 12-18 s: fx {rms['fx']} N, "
                f"fz {rms['fz']} N, ty {rms['ty']} N m. "
                "The paper's Figs. 7-9 (real HRP-2, ankle force sensor) show the measured signals following the "
                "desired ones with sensor noise and visible deviations, which the paper attributes to the compliance "
                "of the foot-ground contact and finds larger after t = 12 s, when the robot 'bounces a little forward "
                "and backwards'; it gives no numbers. Here the sensors are noiseless and MuJoCo's contact is stiff, so "
                "the errors are a few tenths of a newton, and they do not grow after 12 s: the rigid-contact "
                "assumption of eq. 15 holds much better in simulation than on the real foot.")
        out.append("The hands' convergence time is measured from t = 4 s with a 1 cm threshold. The motion "
                   "generator ramps the circle in over [4, 5.5] s from the hands' current pose, so there is no "
                   "initial error to converge from (the paper's Fig. 5 transient came from switching the PD on "
                   "with an offset).")
    if name == "talos-one-foot":
        out.append("The desired ZMP is that of the total ground wrench (both feet in double support, 0-2 s).")
    if m.get("controller_error_t") is not None:
        out.append(f"The controller returned {m['controller_error']} from t = {_f(m['controller_error_t'], '{:.3f}')} s "
                   "(measured theta outside the joint limits): from then on it keeps its last references, which "
                   "the harness holds (zero rate), so the robot stands frozen; the tracking errors after that "
                   "time measure the frozen references, not the controller.")
    out.append("The support sole sinks ~0.46 mm into the compliant floor contact, so the measured CoM height is "
               "~0.5 mm below the rigid-contact reference; 'slip' is the horizontal displacement of RF, mostly "
               "the tangential compliance of MuJoCo's soft contact (it follows fx, no drift with the no-slip solver).")
    return out
