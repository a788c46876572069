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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ifpc.runtime.controller import Status
from ifpc.runtime.references import controller_reference, extremity_rows_in_base, fill_reference_table
from ifpc.sim.faults import Faults, PushSchedule, Sensors
from ifpc.sim.harness import Command, Harness, Log, posture_hold
from ifpc.sim.torque import joint_torques, share_wrench, torque_command
from ifpc.sim.world import FrameError, ServoParams, WorldOptions, build_world

__all__ = ["SimSpec", "sim_spec", "ScenarioError", "InfeasibleReference", "RunResult", "run_scenario",
           "prepare", "simulate", "Trial", "CONTROLLERS"]

#: what drives the servos: the IFPC controller, or the servos alone holding the initial posture
CONTROLLERS = ("ifpc", "hold")
#: angle mode (the controller's joint references to stiff position servos, as on HRP-2) or torque mode (eq. 13's
#: torques to motors, ifpc.sim.torque, beside a low-gain joint PD on the references, ifpc.sim.world.ServoParams)
MODES = ("angle", "torque")


class ScenarioError(ValueError):
    """Bad input for a scenario run (unknown name, missing frames, bad option): one line."""


class InfeasibleReference(ScenarioError):
    """The reference motion fails the runtime's feasibility check (ZMP, f_z or friction)."""


@dataclass(frozen=True)
class SimSpec:
    """How a registered scenario (ifpc.registry) is simulated on one robot: its ``[sim]`` table, its checks,
    and the feet and extremities the robot gives it."""

    name: str
    feet: tuple[str, ...]                  # sole frames (first: the support foot S)
    hands: tuple[str, ...]                 # extremities logged as hand_* (Figs. 5-6)
    swing: str | None                      # swing-foot extremity (logged in S)
    planar: bool
    windows: dict = field(default_factory=lambda: {"0-12 s": (0.0, 12.0), "12-18 s": (12.0, 18.0)})
    marks: tuple = ()
    servo: ServoParams = field(default_factory=ServoParams)
    settle: float = 0.5                    # s standing with the servos holding the posture before t = 0
    checks: tuple = ()                     # ifpc.registry.Check
    notes: tuple[str, ...] = ()            # report notes: formats over the metrics (ifpc.registry.fill)


def sim_spec(defn, model, config) -> SimSpec:
    """The SimSpec of scenario file `defn` on a generated model and its config."""
    from ifpc.registry import leg_length
    from ifpc.runtime.planning import hands, second_foot

    motion, sim = defn.motion, defn.sim
    double = defn.kind == "walk" or any(ph == "double" for _, ph in motion["phases"])
    foot = second_foot(model) if double or "swing" in motion else None
    frames = {e.name: e.frame for e in config.extremities}
    feet = (config.support_frame,) + ((frames[foot],) if foot is not None else ())
    servo = sim.get("servo", {})
    params = ServoParams(bandwidth_hz=float(servo["bandwidth_hz"]), damping_ratio=float(servo["damping_ratio"]),
                         armature=tuple((str(g), float(v)) for g, v in servo.get("armature", ())),
                         armature_rule=0.0 if "armature" in servo else float(servo["armature_rule"]),
                         length=leg_length(model))
    return SimSpec(name=defn.name, feet=feet, hands=tuple(hands(model)) if "hands" in motion else (),
                   swing=foot if "swing" in motion else None, planar=defn.planar,
                   windows={str(k): (float(a), float(b)) for k, a, b in sim.get("windows", ())},
                   marks=tuple((float(t), str(x)) for t, x in sim.get("marks", ())), servo=params,
                   settle=float(sim.get("settle", 0.5)), checks=defn.checks, notes=tuple(defn.notes))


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


def _config_of(model):
    """The RobotConfig a generated folder was derived from (ifpc.derive.config.folder_config: a folder rooted at
    the second foot gets its config rooted there too); one line if it is missing or changed since."""
    from ifpc.derive.config import ConfigError, folder_config

    try:
        return folder_config(model.folder)[1]
    except ConfigError as exc:
        raise ScenarioError(str(exc).splitlines()[0]) from None


def _folder(defn, folder, robot) -> Path:
    """The generated folder a run uses: --folder, the derived (cached) folder of --robot, or the scenario's bundled robot."""
    from ifpc import bundled
    from ifpc.derive.config import ConfigError
    from ifpc.runtime.build import derived

    if folder is not None and robot is not None:
        raise ScenarioError("give --robot CONFIG or --folder FOLDER, not both")
    if robot is not None:
        try:
            return derived(bundled.config_path(robot))
        except ConfigError as exc:
            raise ScenarioError(str(exc).splitlines()[0]) from None
    if folder is not None:
        return Path(folder)
    if not defn.robot:
        raise ScenarioError(f"scenario '{defn.name}' runs on a robot you give: --robot CONFIG (or --folder FOLDER)")
    return bundled.generated_folder(defn.robot)


def prepare(name: str, *, folder=None, robot=None, mu: float = 1.0, scale: float = 1.0, timestep: float = 0.0005,
            world_options: dict | None = None, posture: dict | None = None, faults: Faults | None = None):
    """(spec, generated model, config, motion scenario, world, feasibility report), checked before simulating.
    ``folder``: a generated folder; ``robot``: a robot config (or bundled name), derived once per content
    (ifpc.runtime.build.derived); neither: the scenario's bundled robot. ``faults``: its mass and CoM errors
    go into the simulated robot (the generated model is unchanged).

    Raises :class:`ScenarioError` (unknown scenario, missing keys or frames, a robot that cannot stand) or
    :class:`InfeasibleReference`.
    """
    from ifpc import registry
    from ifpc.runtime import load
    from ifpc.runtime.feasibility import check_motion
    from ifpc.runtime.planning import scenario

    try:
        defn = registry.get(name)
    except KeyError:
        raise ScenarioError(f"unknown scenario '{name}' (valid: {', '.join(registry.names())})") from None
    if not (mu > 0 and math.isfinite(mu)):
        raise ScenarioError(f"--mu must be a positive number, got {mu}")
    model = load(_folder(defn, folder, robot))
    config = _config_of(model)
    robot_m = model.manifest.robot
    if bool(model.planar) != defn.planar:
        kind = "planar" if defn.planar else "3D"
        raise ScenarioError(f"scenario '{name}' needs a {kind} robot; {model.name} is {'planar' if model.planar else '3D'}")
    needs_foot = "swing" in defn.motion or any(ph == "double" for _, ph in defn.motion["phases"])
    if needs_foot and robot_m.second_foot is None:
        raise ScenarioError(f"{config.path}: no second_foot: scenario '{name}' needs the other foot "
                            f"(add second_foot = \"<extremity name>\"; extremities: {', '.join(model.extremity_names) or 'none'})")
    # the soles as derived (a config without [sole] has it from the foot's geometry, recorded in the manifest)
    config = replace(config, sole=robot_m.sole, second_sole=robot_m.second_sole)
    if config.sole is None:
        raise ScenarioError(f"{config.path}: no [sole] table (scenario '{name}' needs the sole rectangle)")
    spec = sim_spec(defn, model, config)
    unknown = sorted(set(posture or {}) - set(model.joint_names))
    if unknown:
        raise ScenarioError(f"posture override: no joint '{unknown[0]}' in {model.name}")
    theta0 = np.array([{**dict(zip(model.joint_names, robot_m.posture)), **(posture or {})}[n] for n in model.joint_names])
    faults = faults or Faults()
    options = WorldOptions(**{**dict(timestep=timestep, mu=mu, feet=spec.feet, servo=spec.servo,
                                     mass_error=faults.mass_error, com_error=faults.com_error),
                              **(world_options or {})})
    try:
        world = build_world(config, model.joint_names, options=options, posture=theta0)
    except FrameError as exc:
        raise ScenarioError(str(exc)) from None
    # a posture the joints cannot hold is refused before the motion is planned
    double = defn.motion["phases"][0][1] == "double"
    soles = (config.sole, config.second_sole or config.sole.mirrored())
    _check_statics(name, model, static_torques(model, theta0, soles, spec.swing if double else None, mu), world)
    try:
        sc = scenario(name, model, config, theta0, scale=scale, mu=mu)
    except ValueError as exc:  # a robot that lacks what the motion needs, or cannot stand it
        raise ScenarioError(str(exc)) from None
    rep = check_motion(sc, mu=mu)
    if not rep.feasible:
        what = {"zmp_margin": "ZMP outside the support polygon", "fz": "f_z < 0 (contact lost)",
                "friction_margin": f"friction cone exceeded (mu = {mu:g})"}
        worst = rep.worst()
        k = rep.violations()[0]
        v, tv = worst[k]
        raise InfeasibleReference(f"infeasible reference for scenario '{name}': {what[k]} "
                                  f"(margin {v:.4g} {rep.UNITS[k]} at t = {tv:.3f} s); nothing simulated")
    return spec, model, config, sc, world, rep


def static_torques(model, theta0, soles, second_foot: str | None, mu: float) -> np.ndarray:
    """The joint torques that hold theta0 at rest: g1 (eq. 13 with ddtheta = dtheta = 0), less the second
    foot's share of the weight through its chain when it stands too (second_foot; ifpc.sim.torque)."""
    theta0 = np.asarray(theta0, dtype=float)
    tau = model.gravity(theta0)
    if second_foot is not None:
        T_l, J_l = model.extremity_in_s(second_foot, theta0)
        tau = joint_torques(tau, J_l, share_wrench(model.g2(theta0), soles, T_l, mu=mu).lf)
    return tau


def _check_statics(name: str, model, tau, world) -> None:
    """A posture that a joint cannot hold within its effort limit is refused before simulating (one line)."""
    lo, hi = world.effort[:, 0], world.effort[:, 1]
    over = np.maximum(tau - hi, lo - tau)
    j = int(np.argmax(over))
    if over[j] > 0:
        raise ScenarioError(f"robot {model.name} cannot hold its posture for scenario '{name}': joint "
                            f"{model.joint_names[j]} needs {tau[j]:.1f} N m at rest, beyond its effort limit "
                            f"[{lo[j]:g}, {hi[j]:g}] N m (model file <limit effort>); nothing simulated")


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
        planar = world.planar
        # what depends on time only, for every tick at once: the reference columns of the log and, for the
        # C controller, its references packed (ifpc_ref_t rows; the extremities referenced in S are moved
        # into B with the measured base at each tick)
        self._ref_rows = [_ref_row(r, r.Q_RF, planar) for r in refs]
        self._table, self._in_s = None, []
        if hasattr(ctrl, "tick_packed") and refs:
            try:
                table = ctrl.reference_table(len(refs))
                self._in_s = fill_reference_table(table, refs, model)
                self._table = table
            except ValueError:  # frames that change during the run: a Reference per tick
                self._table = None
        self._err_cols = [f"ctrl_err_{name}" for name in ctrl.extremity_names]
        self._err_rows = slice(0, 2 if planar else 3)
        self._ext_cols = _ExtremityColumns(spec, planar)

    def _tick(self, k, ref, st, base_acc):
        """The controller's tick on the measured state ``st``: the packed references of tick k (its S-frame
        extremities moved into B with the measured base), or controller_reference's Reference."""
        table = self._table
        if table is None:
            cref = controller_reference(ref, self.model, st.theta, st.dtheta, base_pose=st.base_pose,
                                        base_twist=st.base_twist, base_acc=base_acc)
            return self.ctrl.tick(st.theta, st.dtheta, cref, base_pose=st.base_pose)
        if self._in_s:
            f = table.fields
            names = self.ctrl.extremity_names
            for i in self._in_s:
                f["ext_pose"][k, i], f["ext_vel"][k, i], f["ext_acc"][k, i] = extremity_rows_in_base(
                    ref.extremities[names[i]], st.base_pose, st.base_twist, base_acc, self.model.planar)
        return self.ctrl.tick_packed(st.theta, st.dtheta, table.raw[k], base_pose=st.base_pose)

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
        # (read only by a Reference per tick or the S-frame extremities of the packed table)
        if self.prev_twist is not None and self.base_acc_ff and (self._table is None or self._in_s):
            base_acc = (st.base_twist - self.prev_twist) / self.dt
        if self._table is None or self._in_s:
            self.prev_twist = st.base_twist.copy()
        res = self._tick(k, ref, st, base_acc)
        theta_ref, dtheta_ref = res.theta_ref, res.dtheta_ref
        if not res.ok:  # the controller kept its last references: hold them (no rate)
            dtheta_ref = np.zeros_like(dtheta_ref)
            if self.first_error is None:
                self.first_error = (t, res.status.name)
        row = dict(self._ref_rows[k])
        _cmd_row(row, res.wrench, self.world.planar)
        status = res.status
        row["status"] = _STATUS_NAMES[status] if type(status) is Status else status.name
        row["flags"] = int(res.flags)
        rows, err = self._err_rows, res.ext_err
        for j, col in enumerate(self._err_cols):  # the controller's own pose errors (in B)
            e = err[j, rows]
            row[col] = math.sqrt(e.dot(e))  # np.linalg.norm
        e = res.base_err[rows]
        row["ctrl_base_err"] = math.sqrt(e.dot(e))
        row["phase"] = ref.phase
        self._ext_cols(row, ref, s)
        # reference continuity (a jump at the double -> single switch would show here)
        if self.prev_theta_ref is not None:
            if self.prev_dref is None:
                step = (theta_ref - self.prev_theta_ref) / self.dt
                row["dtheta_ref_max"] = float(np.abs(step).max())
            else:  # the step and its change in one (2, nj) array: one abs and one max for both
                both = np.empty((2,) + np.shape(theta_ref))
                step = both[0]
                np.subtract(theta_ref, self.prev_theta_ref, out=step)
                np.divide(step, self.dt, out=step)
                np.subtract(step, self.prev_dref, out=both[1])
                m0, m1 = np.abs(both).max(axis=1).tolist()
                row["dtheta_ref_max"] = m0
                row["ddtheta_ref_max"] = m1 / self.dt
            self.prev_dref = step
        self.prev_theta_ref = np.asarray(theta_ref, float).copy()
        self.joints["t"].append(t)
        self.joints["theta"].append(s.state.theta.copy())
        self.joints["theta_ref"].append(self.prev_theta_ref)
        tau = None
        if self.world.mode == "torque":  # eq. 13, the second foot's share of the ground wrench through its chain
            cmd = torque_command(res, st, self.model, _soles(self.sc), ref.phase, second_foot=self.spec.swing,
                                 mu=self.world.options.mu)
            tau = cmd.tau
            row["share_rf"] = cmd.feet.alpha
            row["cop_clipped"] = int(cmd.feet.clipped)
        return Command(theta_ref, dtheta_ref, row=row, tau=tau)


#: Status -> its name (Enum.name is a slow property)
_STATUS_NAMES = {st: st.name for st in Status}


def _cmd_row(row, W, planar):
    W = (W if type(W) is np.ndarray and W.dtype == np.float64 else np.asarray(W, float)).tolist()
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


class _ExtremityColumns:
    """The hands' and the swing foot's columns of a tick (reference and measured position, hand vz, swing error),
    their names made once: ``self(row, ref, s)`` adds them to ``row``."""

    def __init__(self, spec, planar):
        axes = ("x", "z") if planar else ("x", "y", "z")
        idx = {"x": 0, "y": 1, "z": 2}
        self.hands = []
        for k, h in enumerate(spec.hands):
            pref = "hand" if len(spec.hands) == 1 else h
            cols = [(f"{pref}_{a}_ref", f"{pref}_{a}", idx[a]) for a in axes]
            alias = ([(f"hand_{a}_ref", f"hand_{a}", f"{pref}_{a}_ref", f"{pref}_{a}") for a in axes]
                     if k == 0 and pref != "hand" else [])
            self.hands.append((h, cols, f"{pref}_vz_ref", f"{pref}_vz", alias))
        self.swing = spec.swing
        if spec.swing:
            self.swing_cols = [(f"{spec.swing}_{a}_ref", f"{spec.swing}_{a}", idx[a]) for a in ("x", "y", "z")]
            self.swing_err = f"{spec.swing}_err"

    def __call__(self, row, ref, s):
        exts, fB = ref.extremities, s.frames_B
        for h, cols, vz_ref, vz, alias in self.hands:
            e = exts.get(h)
            if e is None or h not in fB:
                continue
            T = fB[h][:3, 3].tolist()   # the same values as T[i, 3] and p[i], as floats
            p = e.pos.tolist()
            for c_ref, c, i in cols:
                row[c_ref] = p[i]
                row[c] = T[i]
            row[vz_ref] = float(e.vel[2])
            row[vz] = float(s.vel_B[h][2])
            for a_ref, a, c_ref, c in alias:  # the generic hand_* columns follow the first hand
                row[a_ref] = row[c_ref]
                row[a] = row[c]
        sw = self.swing
        if sw and sw in exts and sw in s.frames_S:
            e = exts[sw]
            T = s.frames_S[sw] if e.frame == "S" else fB[sw]
            p = e.pos
            for c_ref, c, i in self.swing_cols:
                row[c_ref] = p[i]
                row[c] = T[i, 3]
            d = T[:3, 3] - p
            row[self.swing_err] = math.sqrt(d.dot(d))  # np.linalg.norm


def _soles(sc) -> tuple:
    """(support sole, second sole) of a scenario, each in its own sole frame (the support one twice without a second foot)."""
    return (sc.sole, sc.second_sole[1] if sc.second_sole is not None else sc.sole)


def torque_hold(model, sc, spec, mu: float):
    """Torque mode's posture hold: the static torques of theta0 (`static_torques`) and the low-gain PD on theta0."""
    theta0 = np.asarray(sc.theta0, dtype=float)
    double = sc.phases[0][1] == "double"
    tau = static_torques(model, theta0, _soles(sc), spec.swing if double else None, mu)

    def policy(t, s):
        return Command(theta0, np.zeros_like(theta0), tau=tau)
    return policy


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


def simulate(name: str, *, duration: float | None = None, folder=None, robot=None, mu: float = 1.0, scale: float = 1.0,
             settle: float | None = None, timestep: float = 0.0005, controller: str = "ifpc",
             faults: Faults | None = None, controller_factory=None, world_options: dict | None = None,
             servo_interp: str = "accel", posture: dict | None = None, video_path=None,
             progress: bool | str = False, mode: str = "angle") -> Trial:
    """Settle, then run scenario ``name`` for ``duration`` s (default: all of it) with ``controller``
    ("ifpc": the IFPC controller on the measured state; "hold": the servos holding the initial
    posture, reading no measurement) under ``faults``; stops early on a fall. No file is written
    except ``video_path`` (an MP4 of the run)."""
    if controller not in CONTROLLERS:
        raise ScenarioError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    faults = faults or Faults()
    if mode not in MODES:
        raise ScenarioError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    world_options = {"mode": mode, **(world_options or {})}
    if video_path is not None:  # the robot's visual meshes, for the video only (they change no physics)
        world_options = {"visual_meshes": True, **(world_options or {})}
    spec, model, config, sc, world, feas = prepare(name, folder=folder, robot=robot, mu=mu, scale=scale, timestep=timestep,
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
    ext_frames = {e.name: f"ifpc_ext_{e.name}" for e in config.extremities}  # sites at the extremity points
    h = Harness(world, control_dt=sc.dt, frames=ext_frames, servo_interp=servo_interp)
    h.reset(sc.theta0)
    hold = torque_hold(model, sc, spec, mu) if mode == "torque" else posture_hold(sc.theta0)
    settle = spec.settle if settle is None else float(settle)
    if settle > 0:  # stand with the servos holding the posture: the contact reaches its static state
        h.run(hold, settle, stop_on_fall=True)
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
        policy = hold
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


def run_scenario(name: str, out=None, *, duration: float | None = None, folder=None, robot=None, mu: float = 1.0,
                 scale: float = 1.0, video: bool = False, progress: bool = True, settle: float | None = None,
                 timestep: float = 0.0005, controller_factory=None, write: bool = True,
                 world_options: dict | None = None, servo_interp: str = "accel",
                 posture: dict | None = None, faults: Faults | None = None, mode: str = "angle") -> RunResult:
    """Run one scenario closed loop and write its outputs to ``out`` (see the module docstring); a walk
    (kind "walk") runs through :func:`ifpc.sim.walk.run_walk` instead."""
    from ifpc.sim.metrics import compute_metrics

    from ifpc.sim.report import plot_all, summary_lines, write_report

    wall0 = time.perf_counter()
    trial = simulate(name, duration=duration, folder=folder, robot=robot, mu=mu, scale=scale, settle=settle, timestep=timestep,
                     faults=faults, controller_factory=controller_factory, world_options=world_options,
                     servo_interp=servo_interp, posture=posture, mode=mode,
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
    extra["planner_choices"] = list(sc.choices)
    extra["mode"] = world.mode
    if world.mode == "torque":
        extra["tau_sat_ticks"] = log.meta.get("tau_sat_ticks", 0)
        extra["tau_sat_joint_ticks"] = log.meta.get("tau_sat_joint_ticks", 0)
        extra["tau_max_ratio"] = _nanmax(log["tau_max_ratio"]) if "tau_max_ratio" in log else None
    extra["status_not_ok"] = int(sum(1 for x in status if str(x).lower() not in ("ok", "0", "0.0")))
    extra["faults"] = trial.faults.as_dict()
    metrics = compute_metrics(log, windows=windows, polygons=polygons, planar=world.planar,
                              extremities=["hand"] * bool(spec.hands) + [spec.swing] * bool(spec.swing), extra=extra)
    metrics["scenario"] = name
    metrics["robot"] = model.name
    metrics["total_wall_time"] = time.perf_counter() - wall0
    checks = evaluate(spec, metrics, T)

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
        if not config.posture:  # solved by ifpc derive: shown as the table to paste
            table = "; ".join(f"{n} = {v:.6f}" for n, v in zip(model.joint_names, sc.theta0))
            extra_notes.append(f"{config.path.name} has no [posture]: the standing posture was solved (ifpc derive "
                               f"prints it as a [posture] table to paste): {table}.")
        write_report(outp, title=f"ifpc sim {name} ({model.name})", description=_description(sc, spec, T, world, metrics.get("t_fall")),
                     metrics=metrics, figures=figures, notes=notes(spec, metrics) + extra_notes, checks=checks,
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
            extra[f"{spec.swing}_err_max_after_3.5s"] = extra["swing_err_max_after_3.5s"] = _nanmax(e[tt >= 3.5])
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
                near, around = extra.get("switch_dtheta_ref_max_near"), extra.get("switch_dtheta_ref_max_around")
                if near is not None and around is not None:  # how far the switch exceeds twice the rates around it
                    extra["switch_jump"] = near - 2.0 * around
    # the mean vertical ground force against the weight: the CoM starts and ends at rest, so they agree
    fz = log["fz"][np.isfinite(log["fz"])] if "fz" in log else np.zeros(0)
    if fz.size:
        extra["weight"] = sc.mass * sc.g0
        extra["fz_mean"] = float(np.mean(fz))
        extra["fz_mean_rel_error"] = abs(extra["fz_mean"] / extra["weight"] - 1.0)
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
    if world.mode == "torque":
        drive = (f"the joint torques of eq. 13 (the second foot's share of the ground wrench through its chain in "
                 f"double support) to motors with the robot's effort limits, beside a {spec.servo.torque_bandwidth_hz:g} Hz "
                 "joint PD on the references")
    else:
        drive = f"joint angle references to stiff position servos ({spec.servo.bandwidth_hz:g} Hz)"
    return (f"{sc.description}. Simulated {T:g} s of {sc.duration:g} s{ran}; MuJoCo {world.model.opt.timestep * 1000:g} ms "
            f"physics, controller every {sc.dt * 1000:g} ms writing {drive}; friction mu = {world.options.mu:g}; "
            f"measured wrench from the contacts (red) and the ankle F/T sensor (blue).")


def evaluate(spec: SimSpec, m: dict, T: float) -> list[tuple[str, bool, str]]:
    """The pass/fail checks of a run of ``T`` s: no fall, the controller's status, then the scenario file's."""
    checks = [("did not fall", not m["fell"], f"fell = {m['fell']}")]
    err_t = m.get("controller_error_t")
    checks.append(("controller status OK or DAMPED throughout", err_t is None,
                   "yes" if err_t is None else f"{m.get('controller_error')} from t = {err_t:.3f} s (references frozen)"))
    return checks + [c for c in (check.evaluate(m, T) for check in spec.checks) if c is not None]


def notes(spec: SimSpec, m: dict) -> list[str]:
    """The report's notes: the fall and the controller's error if any, the scenario file's (those whose
    figures the run has: a run that fell early lacks some), the planner's choices and the contact's."""
    from ifpc.registry import fill
    from ifpc.sim.report import _f

    out = []
    if m.get("fell"):
        out.append(f"The robot fell at t = {_f(m.get('t_fall'), '{:.3f}')} s (CoM below 60 % of its initial height "
                   "or base tilt over 45 deg); the run stopped there and every figure covers 0 to the fall.")
    out += [text for text in (fill(n, m) for n in spec.notes) if text is not None]
    if m.get("planner_choices"):
        out.append("Motion chosen for this robot: " + "; ".join(m["planner_choices"]) + ".")
    if m.get("controller_error_t") is not None:
        out.append(f"The controller returned {m['controller_error']} from t = {_f(m['controller_error_t'], '{:.3f}')} s "
                   "(measured theta outside the joint limits): from then on it keeps its last references, which "
                   "the harness holds (zero rate), so the robot stands frozen; the tracking errors after that "
                   "time measure the frozen references, not the controller.")
    out.append("The support sole sinks ~0.46 mm into the compliant floor contact, so the measured CoM height is "
               "~0.5 mm below the rigid-contact reference; 'slip' is the horizontal displacement of RF, mostly "
               "the tangential compliance of MuJoCo's soft contact (it follows fx, no drift with the no-slip solver).")
    return out
