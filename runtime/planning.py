"""Motion planning: a registered scenario's motion (ifpc.registry) built for one robot, and the
null-space posture it plans (paper section 2).

`build(defn, model, ...)` turns the ``[motion]`` table of a scenario file into a `Scenario`:

* the CoM: r_G(t) = r_G(0) [+ a blend over the support sole centre, `com_to_support`]
  + a(t) (x sin(w (t - t0)), 0, z (cos(w (t - t0)) - 1)) with w = 2 pi / period and the envelope a(t)
  rising 0 -> 1 over `ramp_in` from t0 and falling 1 -> 0 over `ramp_out` until t_stop: the top of
  the ellipse is the start (`centred=True`: centred on it, the paper's literal "around the initial
  CoM", beyond the sagittal HRP-2's and Talos' reach). For ``paper`` this is eq. 21 in [2, 10] s
  (x 2.5 cm, z 5 cm, T 2 s). Why not centred: the sagittal HRP-2 stands with its CoM at 0.811 m and
  reaches at most 0.8595 m with the knee straight (a singular leg), less than the 0.861 m a centred
  ellipse needs. At t0 a = a' = a'' = 0: the CoM starts at rest; after t_stop it is back, at rest.
  L_G = 0.
* the hands (every extremity but the robot's second foot; a robot without any skips them): circles
  of `radius` in the x-z plane of B, orientation held, run top -> front -> bottom -> back as in the
  paper, ramped in over one period from t0; centred on the hand's start, or (`lowest_at_start`)
  with the start as the lowest point. With `plan_posture = [t0, t1]` the posture reference blends
  over [t0, t1] into `plan_posture(...)`'s null-space posture for the circles.
* the second foot (`[motion.swing]`): its S-frame pose from theta0 raised by `lift` over [t0, t1].
* the phases ("single": the support foot only; "double": both feet, Q_RF the total ground wrench).

With ``scale = "leg_length"`` every length is multiplied by ``leg_length(model) /
reference_leg_length`` (ifpc.registry.leg_length), then the hand circles are halved while the reach
check (`check_reach`) fails or its path enters the inner half of a joint's limit band (`LIMIT_BAND`), and the CoM amplitudes while the feasibility check (`check_motion`)
fails or leaves less than `zmp_margin` (at most 40 % of the sole's half-width) of ZMP margin, at
most `halvings` times each. With ``angular_momentum = "planned"`` L_G(t) is that of a kinematic plan of the
motion with the base orientation held (`planned_angular_momentum`), not zero. `Scenario.choices` says what was chosen and why, and a motion that is
still infeasible raises `Unstandable` (one line).

    sc = scenario("paper")                 # or scenario("one-foot", model), scenario("paper", model, config, theta0)
    ref = sc.sample(2.5)
    ref.Q_RF, ref.zmp, ref.extremities["hand"].pos

The robot's sole(s), posture, second foot, joint limits and g0 come from its generated folder's
manifest (`ifpc.manifest`), or the sole and posture from a RobotConfig given as `config`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from ifpc import bundled, registry
from ifpc.conventions import Sole, so3_exp, so3_log

from .curves import Blend, Constant, Curve, Ellipse, Sampled, smoothstep
from .load import load
from .references import ExtremityPlan, Scenario


#: damping of the kinematic plan's least squares (m or rad): a singular task does not jump the plan
DAMPING = 1e-4

#: the controller's joint-limit band, a fraction of each joint's range (IFPC_LIMIT_BAND in runtime/c/ifpc.h)
LIMIT_BAND = 0.1


class UnknownScenario(ValueError):
    """A scenario name that is not in the registry; the message lists the valid ones."""


class Unstandable(ValueError):
    """A robot on which a scenario's motion stays infeasible after every reduction (one line)."""


def _robot_data(model, config, theta0) -> tuple[Sole, np.ndarray]:
    """(support sole, theta0) from a RobotConfig (its [sole] and [posture]), or the model's manifest."""
    robot = model.manifest.robot
    sole = robot.sole if config is None or config.sole is None else config.sole
    if sole is None:
        raise ValueError(f"{model.name}: the robot config has no [sole] table (needed for the support polygon)")
    if theta0 is None:
        theta0 = robot.posture if config is None or not config.posture else \
            [float(config.posture.get(n, 0.0)) for n in model.joint_names]
    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (model.nj,):
        raise ValueError(f"theta0: expected shape ({model.nj},), got {theta0.shape}")
    return sole, theta0


def second_foot(model) -> str | None:
    """The extremity that is the robot's other foot (config `second_foot`, recorded in the manifest)."""
    return model.manifest.robot.second_foot


def held(model, theta, names) -> dict[str, ExtremityPlan]:
    """Plans that hold extremities `names` where `theta` puts them, in B (what a motion does not move)."""
    zero = np.zeros(model.nj)
    poses = {n: model.extremity(n, theta, zero).pose for n in names}
    return {n: ExtremityPlan("B", Constant(tuple(T[:3, 3])), T[:3, :3].copy()) for n, T in poses.items()}


def hands(model) -> list[str]:
    """The extremities a scenario moves in B: every one but the second foot."""
    return [n for n in model.extremity_names if n != second_foot(model)]


def _hand_plan(model, name, theta0, t_start, radius=0.05, period=1.5, bottom_at_start=False):
    """A circle in the x-z plane of B, fixed orientation, run top -> front -> bottom -> back as in the paper
    (x = r sin, z = r cos), ramped in over one period from t_start. Centred on the hand's position in theta0,
    or (bottom_at_start) centred `radius` above it, the start being its lowest point."""
    pose = model.extremity(name, theta0, np.zeros(model.nj)).pose
    p0 = tuple(pose[:3, 3])
    if bottom_at_start:  # phase shifted by pi: x = -r sin, z = r (1 - cos), the same sense of rotation
        circle = Ellipse(u=(-radius, 0.0, 0.0), v=(0.0, 0.0, -radius), period=period, t0=t_start, ramp_in=period,
                         through_start=True)
    else:
        circle = Ellipse(u=(radius, 0.0, 0.0), v=(0.0, 0.0, radius), period=period, t0=t_start, ramp_in=period)
    return ExtremityPlan("B", Constant(p0) + circle, pose[:3, :3].copy())



def plan_posture(model, plans: Mapping[str, ExtremityPlan], theta0, t_end: float, mean_over: float, *,
                 dt: float = 0.005, band: float = 0.2, push: float = 30.0, weight: float = 50.0,
                 armature: float = 0.1, pull: float = 1.0) -> np.ndarray:
    """A null-space posture reference for redundant extremity chains, planned kinematically (paper
    section 2: reachability and joint limits are the motion planner's business).

    Walks the B-frame references of `plans` from theta0 over [0, t_end] by velocity-level inverse
    kinematics over the union of their chain joints (every other joint stays at theta0): each dt the
    pose error plus dt times the reference twist, resolved in the metric the controller uses
    (W = S^-1 (D11 + armature I) S^-1, S the joint-limit weights) around a null-space step that pulls
    towards theta0 (`pull`, 1/s) and pushes out of bands of width `band` x range next to the limits
    (`push` (band - distance), 1/s; weights up to 1 + `weight`). Returns theta0 with the chain joints
    replaced by their mean over the last `mean_over` s: a configuration (not necessarily on the
    extremities' self-motion manifold; the controller's null-space PD finds the nearest one) about
    which the motion stays well inside the limits. Deterministic; about 0.1 s per simulated second.
    """
    theta = np.array(theta0, dtype=float)
    names = [n for n, p in plans.items() if p.frame == "B"]
    joints = sorted({j for n in names for j in model.extremity_joints[n]})
    if not names or len(joints) <= 6 * len(names):
        return theta
    col = {j: c for c, j in enumerate(joints)}
    robot = model.manifest.robot
    lo, hi = (np.asarray(x, dtype=float)[joints] for x in (robot.theta_min, robot.theta_max))
    width = band * (hi - lo)
    zero = np.zeros(model.nj)
    ts = np.arange(int(round(t_end / dt)) + 1) * dt
    ders = {n: plans[n].pos.derivs(ts) for n in names}
    keep = ts >= t_end - mean_over - 1e-9
    acc = np.zeros(len(joints))
    for i in range(ts.size):
        J = np.zeros((6 * len(names), len(joints)))
        step = np.zeros(6 * len(names))
        for k, n in enumerate(names):
            x = model.extremity(n, theta, zero)
            for c, j in enumerate(x.joints):
                J[6 * k:6 * k + 6, col[j]] = x.jac[:, c]
            d = ders[n][:, i]
            err = np.concatenate([d[0] - x.pose[:3, 3], so3_log(plans[n].rot @ x.pose[:3, :3].T)])
            step[6 * k:6 * k + 6] = err + dt * np.concatenate([d[1], np.zeros(3)])
        q = theta[joints]
        a_lo = np.clip((width - (q - lo)) / width, 0.0, None)
        a_hi = np.clip((width - (hi - q)) / width, 0.0, None)
        s_w = 1.0 / np.sqrt(1.0 + weight * (np.minimum(a_lo, 1.0) ** 2 + np.minimum(a_hi, 1.0) ** 2))
        M = model.mass_matrix(theta)[np.ix_(joints, joints)] + armature * np.eye(len(joints))
        L = np.linalg.cholesky(M)
        T = s_w[:, None] * np.linalg.inv(L).T        # x = T y: the metric's coordinates
        q0 = dt * (pull * (np.asarray(theta0, float)[joints] - q) + push * width * (a_lo - a_hi))
        A = J @ T
        theta[joints] = q + q0 + T @ (np.linalg.pinv(A, rcond=1e-8) @ (step - J @ q0))
        if keep[i]:
            acc += theta[joints]
    theta[joints] = acc / keep.sum()
    return theta




def _ellipse(e: dict, k: float, centred: bool) -> Ellipse:
    return Ellipse(u=(e["x"] * k, 0.0, 0.0), v=(0.0, 0.0, e["z"] * k), period=e["period"], t0=e["t0"],
                   ramp_in=e["ramp_in"], t_stop=e["t_stop"], ramp_out=e["ramp_out"], through_start=not centred)


def _describe(defn, model, motion: dict, com_k: float, radius: float | None, centred: bool, lift: float | None) -> str:
    e = motion["com_ellipse"]
    summary = defn.summary or model.name
    where = "centred on the start" if centred else "top at the start"
    parts = [f"{summary}: CoM ellipse x {100 * e['x'] * com_k:.3g} cm, z {100 * e['z'] * com_k:.3g} cm ({where}), "
             f"T {e['period']:g} s, from {e['t0']:g} s to rest by {e['t_stop']:g} s"]
    if "com_to_support" in motion:
        a, b = motion["com_to_support"]
        parts.insert(0, f"{summary}: CoM over the support sole ({a:g}-{b:g} s, double support)")
        parts[1] = parts[1].split(": ", 1)[1]
    if lift is not None:
        s = motion["swing"]
        parts.append(f"second foot up {100 * lift:.3g} cm ({s['t0']:g}-{s['t1']:g} s)")
    if radius is not None:
        h = motion["hands"]
        start = "lowest point at" if h.get("lowest_at_start") and not centred else "centred on"
        parts.append(f"hands {100 * radius:.3g} cm circles ({start} the start), T {h['period']:g} s, from {h['t0']:g} s")
    return "; ".join(parts)


def build(defn: registry.ScenarioDef, model, config=None, theta0=None, *, scale: float = 1.0,
          centred: bool = False, radius: float | None = None, com_factor: float = 1.0) -> Scenario:
    """The motion of scenario `defn` on `model` (see the module docstring); `scale` multiplies the CoM
    amplitudes on top of the file's (and the leg-length) scaling, `radius` and `com_factor` are the
    reduced hand radius and CoM factor that `scenario` chooses for a scaled motion."""
    motion = defn.motion
    sole, theta0 = _robot_data(model, config, theta0)
    k = 1.0
    if motion.get("scale") == "leg_length":
        k = registry.leg_length(model) / float(motion["reference_leg_length"])
    com_k = k * scale * com_factor
    zero = np.zeros(model.nj)
    r0 = np.asarray(model.com(theta0), dtype=float)
    com = Constant(tuple(r0))
    if "com_to_support" in motion:
        a, b = motion["com_to_support"]
        centre = np.array([*sole.centre, r0[2]])
        com = com + Blend(tuple(centre - r0), float(a), float(b))
    com = com + _ellipse(motion["com_ellipse"], com_k, centred)

    plans: dict[str, ExtremityPlan] = {}
    posture_target, posture_blend, hand_radius = None, (0.0, 1.0), None
    h = motion.get("hands")
    names = hands(model)
    if h is not None and names:
        hand_radius = h["radius"] * k if radius is None else radius
        lowest = bool(h.get("lowest_at_start", False)) and not centred
        plans = {n: _hand_plan(model, n, theta0, h["t0"], radius=hand_radius, period=h["period"],
                               bottom_at_start=lowest) for n in names}
        if "plan_posture" in h:  # the null-space posture for the circles, reached before they start
            posture_target = plan_posture(model, plans, theta0, t_end=h["t0"] + 3 * h["period"], mean_over=h["period"])
            posture_blend = tuple(float(x) for x in h["plan_posture"])
    elif h is not None and defn.planar and not names:
        raise ValueError(f"scenario '{defn.name}' needs a hand extremity, which robot {model.name} lacks "
                         f"(has: {', '.join(model.extremity_names) or 'none'})")

    second, lift = None, None
    if "swing" in motion or any(ph == "double" for _, ph in motion["phases"]):
        foot = second_foot(model)
        if foot is None:
            raise ValueError(f"scenario '{defn.name}' needs the robot's second foot: robot {model.name} has no "
                             "second_foot (config key second_foot = \"<extremity name>\")")
        base, _ = model.base_pose(theta0)
        lf = base @ model.extremity(foot, theta0, zero).pose
        robot = model.manifest.robot
        rect = robot.second_sole or sole.mirrored()  # the manifest has it whenever second_foot is set
        second = (lf, rect)
        if "swing" in motion:
            s = motion["swing"]
            lift = s["lift"] * k
            plans[foot] = ExtremityPlan("S", Constant(tuple(lf[:3, 3])) + Blend((0.0, 0.0, lift), s["t0"], s["t1"]),
                                        lf[:3, :3].copy())
    plans.update(held(model, theta0, [n for n in model.extremity_names if n not in plans]))
    phases = tuple((float(t), str(ph)) for t, ph in motion["phases"])
    return Scenario(name=defn.name, robot=model.name, duration=defn.duration, dt=defn.dt, mass=float(model.mass),
                    planar=model.planar, com=com, extremities=plans, phases=phases, sole=sole, second_sole=second,
                    theta0=theta0, g0=float(model.manifest.robot.g0),
                    description=_describe(defn, model, motion, com_k, hand_radius, centred, lift),
                    steady=None if "steady" not in motion else tuple(float(x) for x in motion["steady"]),
                    posture_target=posture_target, posture_blend=posture_blend)


def _reduced(defn, model, config, theta0, scale: float, centred: bool, mu: float) -> Scenario:
    """A leg-length-scaled motion, reduced until the reach and feasibility checks pass (module docstring)."""
    from .feasibility import check_motion, check_reach

    motion = defn.motion
    halvings = int(motion.get("halvings", 0))
    choices = []
    sc = build(defn, model, config, theta0, scale=scale, centred=centred)
    k = registry.leg_length(model) / float(motion["reference_leg_length"])
    choices.append(f"lengths scaled by leg length {registry.leg_length(model):.3f} m / "
                   f"{float(motion['reference_leg_length']):g} m = {k:.3f}")
    radius = None
    h = motion.get("hands")
    if h is not None and hands(model):
        radius = h["radius"] * k
        robot = model.manifest.robot
        # half the band; a joint that starts inside its band: half its starting distance to the limit
        band = {n: 0.5 * min(LIMIT_BAND * (hi - lo), q - lo, hi - q)
                for n, lo, hi, q in zip(model.joint_names, robot.theta_min, robot.theta_max, sc.theta0)}
        for n in range(halvings + 1):
            reach = check_reach(sc, model)
            first = reach.first_violation()
            # the path must keep out of the inner half of the band where the controller pushes back from the limits
            inside = [(m - band[j], t, j) for m, t, j in zip(reach.joint_margin, reach.t, reach.joint) if j]
            worst = min(inside, default=(np.inf, 0.0, ""))
            if first is None and worst[0] >= 0:
                choices.append(f"hand circles of radius {100 * radius:.3g} cm: the reach check passes, the chain joints "
                               f"keep out of the inner half of the controller's joint-limit bands")
                break
            why = (f"the reach check fails ({first[1]} at t = {first[0]:.2f} s)" if first is not None else
                   f"{worst[2]} enters the inner half of its joint-limit band by {-worst[0]:.3f} rad at t = {worst[1]:.2f} s")
            if n == halvings:
                raise Unstandable(f"robot {model.name}: scenario '{defn.name}': the hand circles stay out of reach "
                                  f"at radius {100 * radius:.3g} cm: {why}")
            choices.append(f"hand radius {100 * radius:.3g} cm halved: {why}")
            radius *= 0.5
            sc = build(defn, model, config, theta0, scale=scale, centred=centred, radius=radius)
    else:
        choices.append(f"no hand circles: robot {model.name} has no extremity besides its feet")
    half = 0.5 * min(sc.sole.x_front - sc.sole.x_back, sc.sole.y_left - sc.sole.y_right)
    need = min(float(motion.get("zmp_margin", 0.0)), 0.4 * half)
    factor = 1.0
    for n in range(halvings + 1):
        if motion.get("angular_momentum") == "planned":
            L, joint_margin = planned_angular_momentum(model, sc)
            sc = replace(sc, angular_momentum=L)
        rep = check_motion(sc, mu=mu)
        margin = rep.worst()["zmp_margin"][0]
        if motion.get("angular_momentum") == "planned" and joint_margin[0] < 0:
            raise Unstandable(f"robot {model.name}: scenario '{defn.name}': the kinematic plan of the motion takes "
                              f"{joint_margin[1]} {-joint_margin[0]:.3f} rad past its limit at t = {joint_margin[2]:.2f} s "
                              "(the legs cannot carry the CoM over the support sole with the base level)")
        if rep.feasible and margin >= need:
            choices.append(f"CoM amplitudes x {factor:g}: ZMP margin {100 * margin:.2f} cm >= {100 * need:.2f} cm, "
                           "f_z > 0 and friction inside the cone")
            break
        why = f"ZMP margin {100 * margin:.2f} cm < {100 * need:.2f} cm" if rep.feasible else \
            f"infeasible ({', '.join(rep.violations())})"
        if n == halvings:
            raise Unstandable(f"robot {model.name} cannot stand scenario '{defn.name}': {why} with the CoM amplitudes "
                              f"x {factor:g} (the solved posture puts the CoM {100 * margin:.1f} cm inside the sole)")
        choices.append(f"CoM amplitudes halved to x {factor / 2:g}: {why}")
        factor *= 0.5
        sc = build(defn, model, config, theta0, scale=scale, centred=centred, radius=radius, com_factor=factor)
    if motion.get("angular_momentum") == "planned":
        choices.append(f"L_G from a kinematic plan with the base orientation held (worst joint-limit margin "
                       f"{joint_margin[0]:.3f} rad, {joint_margin[1]}), not zero")
    return replace(sc, choices=tuple(choices))


def generated_folder(name: str) -> Path:
    """The bundled generated folder scenario `name` runs on (in the checkout or the installed package)."""
    defn = _defn(name)
    if not defn.robot:
        raise ValueError(f"scenario '{name}' runs on a robot you give (--robot CONFIG or --folder FOLDER)")
    return bundled.generated_folder(defn.robot)


def _defn(name: str) -> registry.ScenarioDef:
    try:
        return registry.get(name)
    except KeyError:
        raise UnknownScenario(f"unknown scenario '{name}' (valid: {', '.join(registry.names())})") from None


def scenario(name: str, model=None, config=None, theta0=None, *, scale: float = 1.0, centred: bool = False,
             mu: float = 1.0) -> Scenario:
    """Build a registered scenario by name. model: `ifpc.runtime.load(...)` of a generated folder (default:
    the scenario's bundled robot); config: a RobotConfig for the sole and posture (default: the folder's
    manifest); theta0: initial joint angles (default: the config's [posture]); scale: CoM amplitude factor;
    centred: CoM ellipse centred on its start instead of topped by it; mu: the friction coefficient of the
    feasibility check that reduces a leg-length-scaled motion."""
    defn = _defn(name)
    if defn.kind != "motion":
        raise ValueError(f"scenario '{name}' is a {defn.kind}: `ifpc sim {name}` plans it and checks its feasibility")
    if model is None:
        model = load(generated_folder(name))
    if bool(model.planar) != defn.planar:
        raise ValueError(f"scenario '{name}' needs a {'planar' if defn.planar else '3D'} robot; "
                         f"{model.name} is {'planar' if model.planar else '3D'}")
    if defn.motion.get("scale") == "leg_length":
        return _reduced(defn, model, config, theta0, scale, centred, mu)
    sc = build(defn, model, config, theta0, scale=scale, centred=centred)
    if defn.motion.get("angular_momentum") == "planned":
        sc = replace(sc, angular_momentum=planned_angular_momentum(model, sc)[0])
    return sc


def planned_angular_momentum(model, sc: Scenario, *, dt: float = 0.01, iterations: int = 4,
                             pull: float = 1.0, start=None) -> tuple[Curve, tuple[float, str, float]]:
    """L_G(t) of the scenario's motion with the base orientation held (paper section 2: L_G is the motion
    planner's), and the worst joint-limit margin of that plan: (rad or m, negative: outside; joint; time).

    Why: with L_G = 0 a robot whose mass is in its legs (Alexander: 2.1 kg above the pelvis of 49 kg)
    cannot lean its legs to move the CoM sideways, since leaning them is angular momentum that nothing
    above the pelvis can cancel; the controller then rolls the light pelvis instead, until a hip roll
    reaches its limit. The plan: every sample dt, Newton steps on the stacked tasks (CoM at the
    reference, base orientation at its start, the S-frame extremities (the swing foot) at their
    references) over the joints of no B-frame chain (the hands' chains stay at theta0: their motion is
    the controller's null-space business, and an arm hanging straight is a singular start), with a
    null-space pull towards theta0 (`pull`, 1/s); theta' by central differences; L_G = the angular rows
    of h_S minus r_G x (m r_G'); its derivatives by finite differences; interpolated C3. The plan starts
    at `start` (default theta0; a walk's segment starts where the robot is) and its base orientation is
    brought from start's to theta0's (the nominal posture's, level) along a septic smoothstep over the plan.
    """
    ts = sc.times(dt)
    refs = sc.sample_many(ts)
    theta0 = np.asarray(sc.theta0, dtype=float)
    theta = np.array(theta0 if start is None else start, dtype=float)
    R_goal = model.base_pose(theta0)[0][:3, :3]
    R_start = model.base_pose(theta)[0][:3, :3]
    turn = so3_log(R_start.T @ R_goal)
    blend = smoothstep(ts / max(sc.duration, dt))[0]
    robot = model.manifest.robot
    lo, hi = np.asarray(robot.theta_min, float), np.asarray(robot.theta_max, float)
    thetas = np.zeros((ts.size, model.nj))
    in_b = {j for n, p in sc.extremities.items() if p.frame == "B" for j in model.extremity_joints[n]}
    free = [j for j in range(model.nj) if j not in in_b]
    for i, ref in enumerate(refs):
        for _ in range(iterations):
            rows, errs = [], []
            rows.append(model.d21(theta)[:3] / sc.mass)                   # CoM: m r_G' = D21[linear] theta'
            errs.append(ref.com - model.com(theta))
            T_sb, J_b = model.base_pose(theta)
            rows.append(J_b[3:])
            errs.append(so3_log(R_start @ so3_exp(blend[i] * turn) @ T_sb[:3, :3].T))
            for n, e in ref.extremities.items():
                if e.frame == "S":
                    T, J = model.extremity_in_s(n, theta)
                    rows.append(J)
                    errs.append(np.concatenate([e.pos - T[:3, 3], so3_log(e.rot @ T[:3, :3].T)]))
            J, err = np.vstack(rows)[:, free], np.concatenate(errs)
            Jp = J.T @ np.linalg.inv(J @ J.T + DAMPING**2 * np.eye(J.shape[0]))   # damped: no jump at a singularity
            q = theta[free]
            theta[free] = q + Jp @ err + (np.eye(len(free)) - Jp @ J) @ (dt * pull * (theta0[free] - q))
        if not np.abs(err).max() < 0.01:  # lost the path: the plan is not a motion of this robot
            raise Unstandable(f"robot {model.name}: scenario '{sc.name}': the kinematic plan of the motion loses "
                              f"its path at t = {ts[i]:.2f} s (task error {np.abs(err).max():.3g} m or rad)")
        thetas[i] = theta
    dtheta = np.gradient(thetas, dt, axis=0)
    L = np.zeros((ts.size, 3))
    for i in range(ts.size):
        h = model.momentum(thetas[i], dtheta[i])
        r = model.com(thetas[i])
        L[i] = h[3:] - np.cross(r, h[:3])
    d = np.zeros((4, ts.size, 3))
    d[0] = L
    for k in range(1, 4):
        d[k] = np.gradient(d[k - 1], dt, axis=0)
    margins = np.minimum(thetas - lo, hi - thetas)
    i, j = np.unravel_index(int(np.argmin(margins)), margins.shape)
    return Sampled(float(ts[0]), dt, d), (float(margins[i, j]), model.joint_names[j], float(ts[i]))
