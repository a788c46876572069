"""Motion planning: the bundled scenarios and the null-space posture they plan (paper section 2).

Scenarios (`SCENARIOS`, built by `scenario(name)`):

* ``paper`` (robots/hrp2_sagittal, planar; the paper's section 4 experiment, eq. 21):
  r_G(t) = r_G(0) + a(t) (0.025 sin(pi t), 0, 0.05 (cos(pi t) - 1)) with the envelope a(t)
  rising 0 -> 1 over the first period [0, 2] s and falling 1 -> 0 over [10, 12] s. In the
  steady part [2, 10] s this is eq. 21 exactly (x amplitude 2.5 cm, z amplitude 5 cm, period
  2 s) about the centre r_G(0) - (0, 0, 0.05): the top of the ellipse is the initial CoM, so the
  CoM only goes down (z in [z_G(0) - 0.10, z_G(0)]). Why not centred on r_G(0): the sagittal
  HRP-2 stands with its CoM at 0.811 m and reaches at most 0.8595 m with the knee straight
  (a singular leg), less than the 0.861 m a centred ellipse needs. At t = 0 the offset is 0
  (x: sin 0 = 0, z: cos 0 - 1 = 0) and a = a' = a'' = 0 makes velocity and acceleration 0.
  After 12 s the CoM is back at r_G(0), at rest. L_G = 0.
  The hand circles in the x-z plane of B about its initial position: p(t) = p(0) +
  b(t) 0.05 (sin(w (t - 4)), 0, cos(w (t - 4))), w = 2 pi / 1.5, with b rising 0 -> 1 over
  [4, 5.5] s (held still before 4 s, moving until the end). Orientation held. 18 s, single support.
* ``talos-one-foot`` (robots/talos): starts in half-sitting on both feet (double support).
  [0, 2] s the CoM moves over the centre of the right sole; at 2 s single support; [2, 3] s the
  left foot rises 5 cm (its reference is in S); from 3 s the CoM follows an ellipse of half the
  paper's amplitudes (0.0125 sin, 0.025 (cos - 1), phase from 3 s, period 2 s; top at the CoM
  over the foot, as in `paper`) with envelope up over [3, 5] s and down over [10, 12] s;
  from 4 s both hands follow 5 cm circles in the x-z plane of B as in `paper` (same period,
  ramp and sense, orientation held), but with the start as their lowest point (centre 5 cm
  above the hands' initial positions): in half-sitting Talos' arms hang within 1 cm of full
  extension (shoulder-wrist 0.529 of 0.539 m), so every point below the start would need the
  torso to pitch forward 0.3-0.8 rad. L_G = 0. 18 s. The left foot stays up.
  Motion planning of the redundancy: the hands' 12 task rows leave 4 of the 16 torso and arm
  joints free, and half-sitting is a poor null-space posture for the circles (arm_*_2 starts
  0.17 rad from its limit; the controller, pulled towards half-sitting, drives torso_2 or
  arm_*_1 past their limits within a second of the start of the circles). `plan_posture` walks the circles kinematically with joint-limit
  avoidance and returns the mean configuration; the posture reference (MotionRef.posture) blends
  from theta0 into it over [0, 1.9] s, in double support with the hands still, before the switch.

`centred=True` (`ifpc check-motion --centred`) centres both CoM ellipses (and Talos' hand circles)
on their start point instead (the paper's literal "around the initial CoM"; beyond the sagittal
HRP-2's reach, and beyond Talos' arms' reach).

    sc = scenario("paper")                 # or scenario("paper", model, config, theta0)
    ref = sc.sample(2.5)
    ref.Q_RF, ref.zmp, ref.extremities["hand"].pos

The robot's sole, posture, joint limits and g0 come from its generated folder's manifest
(`ifpc.manifest`), or the sole and posture from a RobotConfig given as `config`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ifpc import bundled
from ifpc.conventions import Sole, so3_log

from .curves import Blend, Constant, Ellipse
from .load import load
from .references import ExtremityPlan, Scenario


class UnknownScenario(ValueError):
    """A scenario name that is not in SCENARIOS; the message lists the valid ones."""


def _robot_data(model, config, theta0) -> tuple[Sole, np.ndarray]:
    """(support sole, theta0) from a RobotConfig (its [sole] and [posture]), or the model's manifest."""
    robot = model.manifest.robot
    sole = robot.sole if config is None else config.sole
    if sole is None:
        raise ValueError(f"{model.name}: the robot config has no [sole] table (needed for the support polygon)")
    if theta0 is None:
        theta0 = robot.posture if config is None else [float(config.posture.get(n, 0.0)) for n in model.joint_names]
    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (model.nj,):
        raise ValueError(f"theta0: expected shape ({model.nj},), got {theta0.shape}")
    return sole, theta0


def _need(model, scenario_name: str, names) -> None:
    missing = [n for n in names if n not in model.extremity_names]
    if missing:
        raise ValueError(f"scenario '{scenario_name}' needs extremity '{missing[0]}', which robot {model.name} lacks "
                         f"(has: {', '.join(model.extremity_names) or 'none'})")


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


def _common(model, name, duration, dt, com, extremities, phases, sole, theta0, second=None, description="",
            steady=None, posture_target=None, posture_blend=(0.0, 1.0)):
    return Scenario(name=name, robot=model.name, duration=duration, dt=dt, mass=float(model.mass), planar=model.planar,
                    com=com, extremities=extremities, phases=phases, sole=sole, second_sole=second, theta0=theta0,
                    g0=float(model.manifest.robot.g0), description=description, steady=steady,
                    posture_target=posture_target, posture_blend=posture_blend)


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


def _where(centred: bool) -> str:
    return "centred on the start" if centred else "top at the start"


def paper(model, config=None, theta0=None, *, scale: float = 1.0, centred: bool = False) -> Scenario:
    """The paper's section-4 experiment on the sagittal HRP-2 (see the module docstring).
    centred: the CoM ellipse centred on r_G(0) instead of topped by it (out of the leg's reach)."""
    sole, theta0 = _robot_data(model, config, theta0)
    r0 = tuple(model.com(theta0))
    com = Constant(r0) + Ellipse(u=(0.025 * scale, 0.0, 0.0), v=(0.0, 0.0, 0.05 * scale), period=2.0, t0=0.0,
                                 ramp_in=2.0, t_stop=12.0, ramp_out=2.0, through_start=not centred)
    hands = {n: _hand_plan(model, n, theta0, 4.0) for n in model.extremity_names if "hand" in n}
    if not hands:
        raise ValueError(f"scenario 'paper' needs a hand extremity, which robot {model.name} lacks "
                         f"(has: {', '.join(model.extremity_names) or 'none'})")
    return _common(model, "paper", 18.0, 0.005, com, hands, ((0.0, "single"),), sole, theta0,
                   description=f"HRP-2 sagittal: CoM ellipse x 2.5 cm, z 5 cm ({_where(centred)}), T 2 s, to rest by 12 s; "
                               "hands 5 cm circles, T 1.5 s, from 4 s",
                   steady=(2.0, 10.0))


def talos_one_foot(model, config=None, theta0=None, *, scale: float = 1.0, centred: bool = False) -> Scenario:
    """Talos: CoM over the right foot in double support, lift the left foot, ellipse and hand circles."""
    _need(model, "talos-one-foot", ("right_hand", "left_hand", "left_foot"))
    sole, theta0 = _robot_data(model, config, theta0)
    zero = np.zeros(model.nj)
    r0 = np.asarray(model.com(theta0))
    centre = np.array([0.5 * (sole.x_front + sole.x_back), 0.5 * (sole.y_left + sole.y_right), r0[2]])
    com = (Constant(tuple(r0)) + Blend(tuple(centre - r0), 0.0, 2.0)
           + Ellipse(u=(0.0125 * scale, 0.0, 0.0), v=(0.0, 0.0, 0.025 * scale), period=2.0, t0=3.0, ramp_in=2.0,
                     t_stop=12.0, ramp_out=2.0, through_start=not centred))
    base, _ = model.base_pose(theta0)
    lf = base @ model.extremity("left_foot", theta0, zero).pose
    hands = {n: _hand_plan(model, n, theta0, 4.0, bottom_at_start=not centred) for n in ("right_hand", "left_hand")}
    # the arms' null-space posture for the circles, reached (hands still) in double support, before the switch
    ready = plan_posture(model, hands, theta0, t_end=4.0 + 1.5 + 3.0, mean_over=1.5)
    plans = dict(hands)
    plans["left_foot"] = ExtremityPlan("S", Constant(tuple(lf[:3, 3])) + Blend((0.0, 0.0, 0.05), 2.0, 3.0),
                                       lf[:3, :3].copy())
    mirrored = Sole(sole.x_front, sole.x_back, -sole.y_right, -sole.y_left)
    return _common(model, "talos-one-foot", 18.0, 0.005, com, plans, ((0.0, "double"), (2.0, "single")), sole,
                   theta0, second=(lf, mirrored), posture_target=ready, posture_blend=(0.0, 1.9),
                   description="Talos: CoM over the right foot (0-2 s, double support; the arms to a planned null-space "
                               "posture), left foot up 5 cm (2-3 s), "
                               f"CoM ellipse x 1.25 cm, z 2.5 cm ({_where(centred)}) from 3 s to rest by 12 s, hand circles "
                               f"(5 cm, {'centred on' if centred else 'lowest point at'} the start) from 4 s",
                   steady=(5.0, 10.0))


# name -> (builder, the robot it runs on: a bundled robot's config name, see ifpc.bundled)
SCENARIOS: dict[str, tuple[Callable[..., Scenario], str]] = {
    "paper": (paper, "hrp2_sagittal"),
    "talos-one-foot": (talos_one_foot, "talos_rf"),
}


def generated_folder(name: str) -> Path:
    """The bundled generated folder scenario `name` runs on (in the checkout or the installed package)."""
    return bundled.generated_folder(SCENARIOS[name][1])


def scenario(name: str, model=None, config=None, theta0=None, *, scale: float = 1.0, centred: bool = False) -> Scenario:
    """Build a scenario by name. model: `ifpc.runtime.load(...)` of its generated folder (default: the
    bundled one); config: a RobotConfig for the sole and posture (default: the folder's manifest);
    theta0: initial joint angles (default: the config's [posture]); scale: CoM oscillation amplitude factor;
    centred: CoM ellipse centred on its starting point instead of topped by it (see the module docstring)."""
    if name not in SCENARIOS:
        raise UnknownScenario(f"unknown scenario '{name}' (valid: {', '.join(SCENARIOS)})")
    builder, _ = SCENARIOS[name]
    if model is None:
        model = load(generated_folder(name))
    return builder(model, config, theta0, scale=scale, centred=centred)


