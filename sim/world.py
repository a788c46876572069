"""The simulated world: a robot config loaded in MuJoCo with a floating base, a floor, box soles and servos.

:func:`build_world` turns a robot config (``robots/<name>/robot.toml``) into a :class:`World`:

* the model file is loaded with :func:`ifpc.sim.mjmodel.load_spec` and a floating
  base (``root="planar"`` for a planar config: slide x, slide z, hinge y at the
  top body; ``root="free"`` otherwise);
* a flat floor (plane at z = 0) and one box sole per foot, the support foot's
  matching the config's ``[sole]`` rectangle around S (other feet get the same
  rectangle mirrored in y), its bottom face on the foot's sole frame.  Every
  other geom of the model is made non-colliding, so only soles touch the floor;
  sliding friction ``mu`` on floor and soles;
* angle mode as on HRP-2: one position actuator per theta joint (and per locked
  joint, holding its locked value), a stiff local PD whose gains come from a
  servo bandwidth and damping ratio and the joint's inertia with the support foot
  held (``kp = (D11_ii + armature) w^2``, ``kv = 2 zeta (D11_ii + armature) w``),
  and the reflected rotor inertia as joint armature; each theta servo has a MuJoCo control
  history buffer (``nsample``: 20 ms of physics steps, no delay) that the harness fills with a
  control period's interpolated targets;
* torque mode (``WorldOptions.mode = "torque"``): per theta joint a motor actuator
  ``motor_<joint>`` (ctrl = the feed-forward torque, N m or N) and a low-gain joint PD (the
  position actuator ``servo_<joint>``, same inertia rule at ``ServoParams.torque_bandwidth_hz``,
  3 Hz: kp ~ 355 (D11_ii + armature) N m/rad).  The IFPC feedback acts in task space (eq. 20:
  the extremities, the momentum); it leaves the null-space drift of the redundant joints and
  the model errors (armature, joint friction, mass errors) to this joint-level loop, which is
  kept well below the angle-mode servos so the joints follow the commanded torques.  Locked
  joints keep their angle-mode position servos;
* effort limits: MuJoCo clamps the total actuator force on each joint (motor + PD) to the
  joint's ``actfrcrange`` (from URDF ``<limit effort>`` or MJCF ``actuatorfrcrange``), in C;
  a joint without one is unlimited (``World.effort`` is then -inf, +inf);
* sites: ``ifpc_ext_<extremity>`` at each config extremity's point (its frame moved by its offset),
  ``ifpc_S_<foot>`` at each foot's sole frame (the first is S, the support
  frame with the config's offset) and ``ifpc_ft_<foot>`` at the foot's ankle
  (origin of the first jointed body above the sole), carrying a MuJoCo
  ``force`` and ``torque`` sensor: a 6-axis force/torque sensor as on HRP-2;
* model faults (``WorldOptions.mass_error``, ``com_error``): the simulated robot's masses and
  inertias scaled, its base link's CoM moved, after the servo gains are set from the nominal model.

No state is written here except by :meth:`World.place`, which sets the initial
state once, before a run (support foot flat on the floor, its sole touching).
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ifpc.conventions import G0, Sole
from ifpc.sim.convert import FREE_JOINT, ONE_DOF_JOINTS, matrix_to_quat, quat_to_matrix
from ifpc.sim.faults import perturb_model
from ifpc.sim.mjmodel import compile_spec, load_spec

__all__ = ["ServoParams", "WorldOptions", "Foot", "World", "build_world", "FrameError"]


class FrameError(ValueError):
    """A frame a scenario needs is not in the robot model (one line, names the frame)."""


@dataclass(frozen=True)
class ServoParams:
    """Local joint servo (position actuator) and rotor parameters.

    ``armature`` maps joint-name glob patterns to the reflected rotor inertia
    (kg m^2; first matching pattern wins; ``"*"`` is the default).  The PD gains
    of joint i are ``kp = I_i w^2`` and ``kv = 2 zeta I_i w`` with
    ``w = 2 pi bandwidth_hz`` and ``I_i = max(D11_ii, min_inertia) + armature_i``
    (D11: joint-space inertia with the support foot held, at the initial posture).
    Torque mode's joint PD follows the same rule at ``torque_bandwidth_hz`` (3 Hz: kp 2.25 % of
    the 20 Hz servos'), enough to hold the null-space drift and the model errors the task-space
    feedback leaves (at 1 Hz Talos falls within 5 s of talos-one-foot) while the motors carry the load.
    """

    bandwidth_hz: float = 20.0
    damping_ratio: float = 1.0
    armature: tuple[tuple[str, float], ...] = (("*", 0.3),)
    min_inertia: float = 0.01
    #: numerical stability of the explicit position gain: kp <= M_ii (stability / timestep)^2,
    #: M_ii the joint's own floating-base inertia (with armature) at the initial posture
    stability: float = 0.5
    #: keep the model file's joint damping and friction loss (URDF <dynamics>)
    keep_joint_dynamics: bool = True
    #: torque mode: bandwidth and damping ratio of the low-gain joint PD beside the motors
    torque_bandwidth_hz: float = 3.0
    torque_damping_ratio: float = 1.0

    #: armature from the robot's mass and size instead of `armature`, when > 0: a_i = armature_rule m_i length^2,
    #: m_i the mass joint i moves (its subtree seen from the base), length the robot's leg length (m): the
    #: reflected rotor inertia of a geared joint grows with the load its motor is sized for. With 0.05 this gives
    #: Talos 0.09-1.03 kg m^2 on the legs (its tuned value 0.5), 2.3-2.4 on the torso (0.5), 0.29-0.56 on the
    #: upper arms (0.2) and 0.1-0.22 on the wrists (0.1): the tuned values' order of magnitude.
    armature_rule: float = 0.0
    length: float = 1.0

    def armature_of(self, joint: str) -> float:
        for pattern, value in self.armature:
            if fnmatch.fnmatchcase(joint, pattern):
                return float(value)
        return 0.0


@dataclass(frozen=True)
class WorldOptions:
    """Physics options of the simulated world."""

    timestep: float = 0.0005
    mu: float = 1.0
    #: sole frames that get a box sole; the first is the support foot (default: the config's support frame)
    feet: tuple[str, ...] = ()
    sole_thickness: float = 0.02
    #: contact softness (MuJoCo solref: time constant s, damping ratio) and impedance (solimp).
    #: The impedance rises from 0 at zero penetration to 0.95 at 1 mm: the force of a contact
    #: grows from zero as the sole sinks in (a compliant sole), so a lightly loaded sole edge
    #: leaves and touches the floor without the force impulses a hard-at-contact impedance
    #: (MuJoCo's default 0.9) gives when the edge's contact points appear and vanish.
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.0, 0.95, 0.001, 0.5, 2.0)
    integrator: str = "implicitfast"
    #: pyramidal friction cone with MuJoCo's no-slip post-solver: soft contacts otherwise let a
    #: loaded sole creep (~0.3 mm/s under 57 N with the elliptic cone; noslip has no effect on it)
    cone: str = "pyramidal"
    impratio: float = 1.0
    noslip_iterations: int = 10
    servo: ServoParams = field(default_factory=ServoParams)
    #: add visual-only capsules from every body without geoms to its children (links without a loadable visual)
    visual_skeleton: bool = True
    #: load the URDF's visual meshes (for a video; takes time): non-colliding, massless, geom group 1
    visual_meshes: bool = False
    #: the joint inertia behind each servo's gains: D11_ii with the support foot held ("support"), or the largest
    #: over every foot held in turn ("feet": a walk, where each leg carries the body in its stance)
    servo_inertia: str = "support"
    #: model faults of the simulated robot (:func:`ifpc.sim.faults.perturb_model`): link masses and inertias
    #: x (1 + mass_error), the base link's CoM moved by com_error m along its x axis; the servo gains stay
    mass_error: float = 0.0
    com_error: float = 0.0
    #: "angle": position servos track the references; "torque": motors take Command.tau beside a low-gain PD
    mode: str = "angle"


@dataclass
class Foot:
    """One foot of the world: its sole geom, sole-frame site, ankle F/T site and sensors."""

    name: str
    frame: str
    body: int              # body holding the sole frame
    site: int              # site at the sole frame (S for the support foot)
    sole_geom: int
    ft_site: int
    ft_body: int           # body whose interaction with its parent the sensor measures
    force_adr: int
    torque_adr: int
    subtree_mass: float    # mass below the sensor (the ft body's subtree)
    sole: Sole             # the sole rectangle in the foot's sole frame


@dataclass
class World:
    """A compiled simulation model with everything the harness needs indexed."""

    config: object
    model: mujoco.MjModel
    data: mujoco.MjData
    options: WorldOptions
    joint_names: list[str]
    planar: bool
    theta_qadr: np.ndarray
    theta_dadr: np.ndarray
    theta_act: np.ndarray
    locked_act: np.ndarray
    locked_values: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    armature: np.ndarray
    feet: list[Foot]
    base_body: int
    root_body: int
    floor_geom: int
    root_qadr: int
    root_dadr: int
    mass: float
    mode: str = "angle"
    #: torque mode: the motor actuator of each theta joint (generated joint order; empty in angle mode)
    motor_act: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: (nj, 2) lower and upper limit of each theta joint's total actuator force (-inf, +inf: unlimited)
    effort: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def support(self) -> Foot:
        return self.feet[0]

    @property
    def nj(self) -> int:
        return len(self.joint_names)

    def foot(self, name_or_frame: str) -> Foot:
        for f in self.feet:
            if name_or_frame in (f.name, f.frame):
                return f
        raise FrameError(f"no foot {name_or_frame!r} in the world (have: {', '.join(f.frame for f in self.feet)})")

    # -- initial state ---------------------------------------------------------------
    def place(self, theta, *, locked: dict[str, float] | None = None) -> None:
        """Set the initial state (once, before a run): joints at ``theta``, zero velocity,
        the support sole frame S at the world origin with identity orientation (the
        sole flat on the floor, touching it), servo targets at the same angles."""
        m, d = self.model, self.data
        theta = np.asarray(theta, dtype=float).reshape(-1)
        if theta.shape != (self.nj,):
            raise ValueError(f"theta has {theta.size} values for {self.nj} joints")
        mujoco.mj_resetData(m, d)
        qpos = m.qpos0.copy()
        qpos[self.theta_qadr] = theta
        for k, a in enumerate(self.locked_act):
            jid = int(m.actuator_trnid[a, 0])
            qpos[m.jnt_qposadr[jid]] = self.locked_values[k]
        S = self.support.site
        r = self.root_qadr
        if self.planar:
            # root (x, z, pitch): rotate so S is level, then translate it to the origin
            qpos[r:r + 3] = 0.0
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            R = d.site_xmat[S].reshape(3, 3)
            pitch = math.atan2(R[0, 2], R[0, 0])  # rotation about +y of S
            qpos[r + 2] = -pitch
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            p = d.site_xpos[S].copy()
            qpos[r] -= p[0]
            qpos[r + 1] -= p[2]
        else:
            qpos[r:r + 3] = 0.0
            qpos[r + 3:r + 7] = (1.0, 0.0, 0.0, 0.0)
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            R_bs = d.site_xmat[S].reshape(3, 3).copy()  # root at identity: pose of S in the root frame
            p_bs = d.site_xpos[S].copy()
            R_root = R_bs.T
            qpos[r:r + 3] = -R_root @ p_bs
            qpos[r + 3:r + 7] = matrix_to_quat(R_root)
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        d.ctrl[self.theta_act] = theta
        d.ctrl[self.locked_act] = self.locked_values
        mujoco.mj_forward(m, d)
        R = d.site_xmat[S].reshape(3, 3)
        err = max(np.abs(R - np.eye(3)).max(), np.abs(d.site_xpos[S]).max())
        if err > 1e-9:
            raise RuntimeError(f"could not place the support frame at the origin (error {err:.2e}); is S level in the plane?")


# --------------------------------------------------------------------------- building


def _resolve_frame(spec: mujoco.MjSpec, frame: str):
    """(body, pos, R) of a body or site name: the body holding it and its pose in that body."""
    body = spec.body(frame)
    if body is not None:
        return body, np.zeros(3), np.eye(3)
    site = spec.site(frame)
    if site is not None:
        body = site.parent
        q = np.asarray(site.quat, dtype=float)
        return body, np.asarray(site.pos, dtype=float).copy(), quat_to_matrix(q)
    raise FrameError(f"robot model has no body or site named {frame!r}")


def _jointed_ancestor(body):
    """The body itself or its first ancestor that has a joint (the foot link below the ankle)."""
    b = body
    while b is not None and b.first_joint() is None:
        parent = b.parent
        if parent is None or parent.name == "world" or parent is b:
            break
        b = parent
    return b if b is not None and b.first_joint() is not None else body


def _add_skeleton(spec: mujoco.MjSpec) -> None:
    """Add a visual-only capsule from every robot body without geoms to each of its children."""
    bare = {b.name for b in spec.bodies if b.name != "world" and b.first_geom() is None}
    for b in spec.bodies:
        parent = b.parent
        p = np.asarray(b.pos, dtype=float)
        if parent is None or b.name == "world" or parent.name not in bare or np.linalg.norm(p) < 1e-3:
            continue
        parent.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *p], size=[0.025, 0, 0],
                        contype=0, conaffinity=0, mass=0.0, group=1, rgba=[0.55, 0.55, 0.6, 1])


def build_world(config, joint_names, *, options: WorldOptions | None = None,
                posture=None) -> World:
    """Build the simulation model of a robot config.

    ``config`` is a :class:`ifpc.derive.config.RobotConfig`; ``joint_names`` are the
    theta joints in the generated model's order (``ifpc.runtime.load(folder).joint_names``);
    ``posture`` (theta values, default the config's ``[posture]``) sets the servo gains'
    inertias.  Raises :class:`FrameError` when a foot frame is missing.
    """
    from ifpc.sim.mjcheck import build_model as build_inertia_model, mujoco_terms

    options = options or WorldOptions()
    if options.servo_inertia not in ("support", "feet"):
        raise ValueError(f"WorldOptions.servo_inertia must be 'support' or 'feet', got {options.servo_inertia!r}")
    if options.mode not in ("angle", "torque"):
        raise ValueError(f"WorldOptions.mode must be 'angle' or 'torque', got {options.mode!r}")
    if config.sole is None:
        raise FrameError(f"{config.path}: no [sole] table: the simulator needs the sole rectangle")
    planar = bool(config.planar)
    spec = load_spec(config.model_path, root="planar" if planar else "free", visuals=options.visual_meshes)
    joint_names = list(joint_names)
    feet_frames = list(options.feet) or [config.support_frame]
    if feet_frames[0] != config.support_frame:
        raise FrameError(f"the first foot must be the support frame {config.support_frame!r}, got {feet_frames[0]!r}")

    # physics options
    spec.option.timestep = options.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{options.integrator.upper()}")
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{options.cone.upper()}")
    spec.option.impratio = options.impratio
    spec.option.noslip_iterations = int(options.noslip_iterations)
    spec.option.gravity = [0.0, 0.0, -G0]

    # only soles collide
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    if options.visual_skeleton:
        _add_skeleton(spec)
    spec.compiler.discardvisual = False  # keep the visual-only geoms (URDF loading sets it)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960

    top = spec.worldbody.first_body()
    floor = spec.worldbody.add_geom(
        name="ifpc_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
        contype=1, conaffinity=1, condim=3, friction=[options.mu, 0.005, 0.0001],
        solref=list(options.solref), solimp=list(options.solimp), rgba=[0.8, 0.8, 0.8, 1])
    del floor
    spec.worldbody.add_light(pos=[0, -1.5, 3.0], dir=[0, 0.4, -1])

    h = options.sole_thickness / 2
    foot_specs, held = [], []  # held: (frame, offset) of each sole frame, for the servo inertias
    for k, frame in enumerate(feet_frames):
        body, pos, R = _resolve_frame(spec, frame)
        # the sole frame: the support frame with support_offset, another foot's frame with its extremity's offset
        offset = config.support_offset if k == 0 else next((e.offset for e in config.extremities if e.frame == frame), (0, 0, 0))
        held.append((frame, offset))
        pos = pos + R @ np.asarray(offset, dtype=float)
        sole = config.sole if k == 0 else (config.second_sole or config.sole.mirrored())
        short = "support" if k == 0 else f"foot{k}"
        quat = matrix_to_quat(R)
        site = body.add_site(name=f"ifpc_S_{short}", pos=list(pos), quat=list(quat), size=[0.01, 0.01, 0.01])
        centre = np.array([*sole.centre, h])
        body.add_geom(
            name=f"ifpc_sole_{short}", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(sole.x_front - sole.x_back) / 2, (sole.y_left - sole.y_right) / 2, h],
            pos=list(pos + R @ centre), quat=list(quat),
            contype=1, conaffinity=1, condim=3, friction=[options.mu, 0.005, 0.0001],
            solref=list(options.solref), solimp=list(options.solimp), mass=0.0,
            rgba=[0.2, 0.4, 0.8, 0.6] if k == 0 else [0.8, 0.4, 0.2, 0.6])
        ftb = _jointed_ancestor(body)
        ft = ftb.add_site(name=f"ifpc_ft_{short}", pos=[0.0, 0.0, 0.0], size=[0.012, 0.012, 0.012])
        spec.add_sensor(name=f"ifpc_force_{short}", type=mujoco.mjtSensor.mjSENS_FORCE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=ft.name)
        spec.add_sensor(name=f"ifpc_torque_{short}", type=mujoco.mjtSensor.mjSENS_TORQUE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=ft.name)
        foot_specs.append((short, frame, body.name, site.name, f"ifpc_sole_{short}", ft.name, ftb.name, sole))
    for e in config.extremities:  # the extremity points: their frames moved by the config's offsets
        body, pos, R = _resolve_frame(spec, e.frame)
        body.add_site(name=f"ifpc_ext_{e.name}", pos=list(pos + R @ np.asarray(e.offset, dtype=float)),
                      quat=list(matrix_to_quat(R)), size=[0.005, 0.005, 0.005])

    # joints: theta, locked, unknown
    joints = {j.name: j for j in spec.joints}
    root_names = {"root_x", "root_z", "root_pitch"} if planar else set()
    missing = [n for n in joint_names if n not in joints]
    if missing:
        raise FrameError(f"robot model has no joint {missing[0]!r} (from the generated folder's joint names)")
    locked = dict(config.locked)
    others = [n for n, j in joints.items() if n not in joint_names and n not in locked
              and n not in root_names and int(j.type) != FREE_JOINT]
    if others:
        raise FrameError(f"joint {others[0]!r} is neither a theta joint of the generated model nor locked in the config")

    servo = options.servo
    if not servo.keep_joint_dynamics:
        for j in spec.joints:
            j.damping = 0.0
            j.frictionloss = 0.0
    arm = {n: servo.armature_of(n) for n in list(joint_names) + list(locked)}
    if servo.armature_rule > 0:  # a_i = rule * (mass the joint moves, its subtree from the base) * length^2
        plain = compile_spec(spec, config.model_path)
        for n in arm:
            body = plain.jnt_bodyid[mujoco.mj_name2id(plain, mujoco.mjtObj.mjOBJ_JOINT, n)]
            arm[n] = servo.armature_rule * float(plain.body_subtreemass[body]) * servo.length ** 2
    for n, a in arm.items():
        joints[n].armature = a

    # servo inertias: D11 diagonal with the support foot held (MuJoCo, no armature)
    theta0 = np.asarray(posture if posture is not None
                        else [config.posture.get(n, 0.0) for n in joint_names], dtype=float)
    inertia_model = build_inertia_model(config.model_path)
    if options.servo_inertia != "feet":  # "feet", a walk: every foot supports in turn
        held = held[:1]
    d11 = np.max([np.diag(mujoco_terms(config.model_path, joint_names=joint_names, locked=locked, support_frame=f,
                                       support_offset=np.asarray(o, dtype=float), theta=theta0,
                                       model=inertia_model)["mass_matrix"]) for f, o in held], axis=0)
    torque = options.mode == "torque"
    inert = {n: max(float(d11[i]), servo.min_inertia) + arm[n] for i, n in enumerate(joint_names)}
    for n in locked:
        inert[n] = servo.min_inertia + arm[n]
    for n in list(joint_names) + list(locked):
        low = torque and n not in locked
        w = 2 * math.pi * (servo.torque_bandwidth_hz if low else servo.bandwidth_hz)
        zeta = servo.torque_damping_ratio if low else servo.damping_ratio
        I = inert[n]
        act = spec.add_actuator(name=f"servo_{n}", target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=I * w * w, kv=2 * zeta * I * w)
        if not torque and n not in locked:
            # angle mode: a control history buffer (zero-order hold; no delay: ctrl drives the servo) of the physics
            # steps of up to 20 ms, in which ifpc.sim.harness writes a control period's servo controls, one per
            # step, and steps the period in one mj_step call
            act.nsample, act.interp, act.delay = max(1, math.ceil(0.02 / options.timestep - 1e-9)), 0, 0.0
    for n in joint_names if torque else ():
        spec.add_actuator(name=f"motor_{n}", target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_motor()

    model = compile_spec(spec, config.model_path)
    data = mujoco.MjData(model)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, config.base_frame)
    if base < 0:
        raise FrameError(f"robot model has no body named {config.base_frame!r} (base_frame)")
    if options.mass_error or options.com_error:
        perturb_model(model, data, base, mass_error=options.mass_error, com_error=options.com_error)

    def jid(n):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)

    def aid(n):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"servo_{n}")

    theta_ids = [jid(n) for n in joint_names]
    for n, j in zip(joint_names, theta_ids):
        if int(model.jnt_type[j]) not in ONE_DOF_JOINTS:
            raise FrameError(f"joint {n!r} is not a hinge or slide joint")
    theta_qadr = np.array([model.jnt_qposadr[j] for j in theta_ids], dtype=int)
    theta_dadr = np.array([model.jnt_dofadr[j] for j in theta_ids], dtype=int)
    theta_act = np.array([aid(n) for n in joint_names], dtype=int)
    locked_act = np.array([aid(n) for n in locked], dtype=int)
    locked_values = np.array([float(v) for v in locked.values()])
    kp = np.array([model.actuator_gainprm[a, 0] for a in theta_act])
    kv = np.array([-model.actuator_biasprm[a, 2] for a in theta_act])
    motor_act = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{n}")
                          for n in joint_names if torque], dtype=int)
    effort = np.array([model.jnt_actfrcrange[j] if model.jnt_actfrclimited[j] else (-np.inf, np.inf)
                       for j in theta_ids], dtype=float).reshape(-1, 2)

    feet = []
    for short, frame, bname, sname, gname, ftname, ftbname, sole in foot_specs:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bname)
        ftbid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ftbname)
        fs = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"ifpc_force_{short}")
        ts = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"ifpc_torque_{short}")
        feet.append(Foot(
            name=short, frame=frame, body=bid,
            site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, sname),
            sole_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, gname),
            ft_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ftname),
            ft_body=ftbid, force_adr=int(model.sensor_adr[fs]), torque_adr=int(model.sensor_adr[ts]),
            subtree_mass=float(model.body_subtreemass[ftbid]), sole=sole))

    root_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, top.name)
    root_jnt = int(model.body_jntadr[root_body])
    world = World(
        config=config, model=model, data=data, options=options, joint_names=joint_names, planar=planar,
        theta_qadr=theta_qadr, theta_dadr=theta_dadr, theta_act=theta_act, locked_act=locked_act,
        locked_values=locked_values, kp=kp, kv=kv,
        armature=np.array([arm[n] for n in joint_names]), feet=feet, base_body=base, root_body=root_body,
        floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ifpc_floor"),
        root_qadr=int(model.jnt_qposadr[root_jnt]), root_dadr=int(model.jnt_dofadr[root_jnt]),
        mass=float(mujoco.mj_getTotalmass(model)), mode=options.mode, motor_act=motor_act, effort=effort)
    world.place(theta0)
    # cap kp where the joint's own (floating-base) inertia is too small for the timestep
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    all_act = list(theta_act) + list(locked_act)
    for a in all_act:
        dof = int(model.jnt_dofadr[model.actuator_trnid[a, 0]])
        kp_max = M[dof, dof] * (servo.stability / options.timestep) ** 2
        kp_a = model.actuator_gainprm[a, 0]
        if kp_a > kp_max:
            scale = kp_max / kp_a
            model.actuator_gainprm[a, 0] = kp_max
            model.actuator_biasprm[a, 1] = -kp_max
            model.actuator_biasprm[a, 2] *= math.sqrt(scale)
    world.kp = np.array([model.actuator_gainprm[a, 0] for a in theta_act])
    world.kv = np.array([-model.actuator_biasprm[a, 2] for a in theta_act])
    return world

