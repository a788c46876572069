"""From a URDF or MJCF file to the kinematic tree re-rooted at the support frame S.

Pinocchio's parsers give the tree; this module then

* locks the configured joints and a floating root of the file (an MJCF free joint or a
  slide-slide-hinge planar root), merging them into fixed links (pin.buildReducedModel);
* orders theta depth-first in the model file's order, mapping every joint by name;
* re-roots the tree at the support body, reversing the joints on the path from the support
  body to the file's root (eq. 11 with xi_RF = 0: S is the inertial frame).

A body's frame after re-rooting is the frame right after its (new) parent joint; the joint
moves it by `placement * motion(axis, q)` from the parent body's frame.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..conventions import Sole
from .config import ConfigError, RobotConfig, check_c_text, shown_key
from .native import native_stderr
from .posture import solve_posture
from .sole import sole_from_geometry

_REVOLUTE = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
_UNBOUNDED = {"JointModelRUBX": (1, 0, 0), "JointModelRUBY": (0, 1, 0), "JointModelRUBZ": (0, 0, 1)}
_PRISMATIC = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}
_SNAP = 1e-15


def _snap(a: np.ndarray) -> np.ndarray:
    """Round entries within 1e-15 of 0 or +-1 (URDF rpy round-off) so constants fold exactly."""
    a = np.array(a, dtype=float)
    a[np.abs(a) < _SNAP] = 0.0
    a[np.abs(a - 1.0) < _SNAP] = 1.0
    a[np.abs(a + 1.0) < _SNAP] = -1.0
    return a


@dataclass(frozen=True)
class Pose:
    """A rigid transform: x_parent = R x_child + p."""

    R: np.ndarray
    p: np.ndarray

    @staticmethod
    def identity() -> "Pose":
        return Pose(np.eye(3), np.zeros(3))

    @staticmethod
    def from_se3(m) -> "Pose":
        return Pose(_snap(m.rotation), _snap(m.translation))

    def __mul__(self, other: "Pose") -> "Pose":
        return Pose(_snap(self.R @ other.R), _snap(self.R @ other.p + self.p))

    def inverse(self) -> "Pose":
        return Pose(_snap(self.R.T), _snap(-self.R.T @ self.p))

    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = self.R, self.p
        return out


@dataclass(frozen=True)
class Body:
    """One rigid body of the re-rooted tree.

    `parent` is -1 for the root (the support body). For the others, the body frame is
    `placement * motion(axis, theta[joint])` in the parent's frame, motion being a rotation
    about `axis` (revolute) or a translation along it (prismatic).
    """

    name: str
    parent: int
    joint: int            # index in theta, -1 for the root
    kind: str             # "revolute", "prismatic" or "root"
    placement: Pose
    axis: np.ndarray
    mass: float
    com: np.ndarray       # in the body frame
    inertia: np.ndarray   # about the CoM, body axes


@dataclass(frozen=True)
class Frame:
    """A named frame rigidly attached to a body."""

    name: str
    body: int
    pose: Pose


@dataclass(frozen=True)
class JointInfo:
    """A joint of theta: its name, kind and limits."""

    name: str
    kind: str
    lower: float
    upper: float


@dataclass(frozen=True)
class Stance:
    """How the robot stands: the support sole around RF (from the config, else the support link's
    collision geometry, else None and why), the second foot's extremity and sole when there is
    one, and the reference posture (the config's [posture], 0 elsewhere; or solved, ifpc.derive.posture)."""

    sole: Sole | None
    sole_source: str
    second_foot: str | None = None
    second_sole: Sole | None = None
    posture: dict[str, float] = field(default_factory=dict)
    posture_solved: bool = False


@dataclass(frozen=True)
class Tree:
    """The tree re-rooted at S, bodies in topological order (parents before children)."""

    bodies: tuple[Body, ...]
    joints: tuple[JointInfo, ...]
    support: Frame
    base: Frame
    extremities: dict[str, Frame]
    chains: dict[str, tuple[int, ...]]  # extremity -> body indices from B (exclusive) down to it
    stance: Stance = Stance(None, "none")

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def mass(self) -> float:
        return float(sum(b.mass for b in self.bodies))

    def support_path(self, body: int) -> list[int]:
        """Body indices from `body` up to the root (inclusive of both)."""
        path = [body]
        while self.bodies[path[-1]].parent >= 0:
            path.append(self.bodies[path[-1]].parent)
        return path


# ---------------------------------------------------------------- model file ----

def _urdf_checks(path: Path) -> dict[str, int]:
    """URDF: reject closed loops and unsupported joint types; return joint name -> file position."""
    root = ET.parse(path).getroot()
    parent_of: dict[str, str] = {}
    order: dict[str, int] = {}
    for pos, joint in enumerate(root.iter("joint")):
        if joint.find("parent") is None or joint.find("child") is None:
            continue  # transmission joints and other non-kinematic elements
        name, jtype = joint.get("name"), joint.get("type")
        child = joint.find("child").get("link")
        if jtype in ("floating", "planar"):
            raise ConfigError(f"{path}: joint '{name}': unsupported joint type '{jtype}'")
        if child in parent_of:
            raise ConfigError(f"{path}: link '{child}': closed loop (child of joints '{parent_of[child]}' and '{name}')")
        parent_of[child] = name
        order[name] = pos
    return order


def _mjcf_checks(path: Path) -> None:
    """MJCF: reject closed loops (equality constraints) and unsupported joint types."""
    root = ET.parse(path).getroot()
    for eq in root.iter("equality"):
        for item in eq:
            if item.tag in ("connect", "weld", "joint", "tendon", "flex"):
                label = item.get("name") or item.get("body1") or item.get("joint1") or item.tag
                raise ConfigError(f"{path}: equality '{label}': closed loops are not supported")
    worldbody = root.find("worldbody")
    tops = list(worldbody.iter("body")) if worldbody is not None else []
    top_bodies = list(worldbody.findall("body")) if worldbody is not None else []
    if len(top_bodies) != 1:
        raise ConfigError(f"{path}: worldbody: expected exactly one top-level body (the robot), found {len(top_bodies)}")
    for body in tops:
        is_top = body in top_bodies
        for joint in body.findall("joint"):
            jtype = joint.get("type", "hinge")
            if jtype in ("ball",) or (jtype == "free" and not is_top):
                raise ConfigError(f"{path}: joint '{joint.get('name')}': unsupported joint type '{jtype}'")


def _add_root_sites(model, path: Path) -> None:
    """Pinocchio's MJCF parser drops the sites of a jointless top body: add them as frames of the universe.

    The top body's frame is the universe's frame in that model (its pos is dropped too), so a
    site's placement is its pos/quat in the top body.
    """
    import pinocchio as pin

    worldbody = ET.parse(path).getroot().find("worldbody")
    top = worldbody.find("body") if worldbody is not None else None
    if top is None or top.find("joint") is not None or top.find("freejoint") is not None:
        return
    for site in top.findall("site"):
        name = site.get("name")
        if not name or model.existFrame(name):
            continue
        if any(site.get(k) for k in ("euler", "axisangle", "xyaxes", "zaxis")):
            raise ConfigError(f"{path}: site '{name}': give the orientation of a site in the root body as quat")
        pos = np.array([float(v) for v in site.get("pos", "0 0 0").split()])
        w, x, y, z = (float(v) for v in site.get("quat", "1 0 0 0").split())
        R = pin.Quaternion(w, x, y, z).normalized().matrix()
        model.addFrame(pin.Frame(name, 0, 0, pin.SE3(R, pos), pin.FrameType.OP_FRAME))


def _first_line(*texts: str) -> str:
    """The first non-empty line of the messages, white space folded (console_bridge's 'Error:' prefix dropped)."""
    for text in texts:
        for line in text.splitlines():
            line = " ".join(line.split())
            if line.lower().startswith("error:"):
                line = line[6:].strip()
            if line and not line.startswith("at line"):
                return line
    return "no message"


def _load_pinocchio(path: Path):
    import pinocchio as pin

    chatter: list[str] = []
    try:
        if path.suffix.lower() == ".urdf":
            order = _urdf_checks(path)
            with native_stderr(chatter):
                return pin.buildModelFromUrdf(str(path)), order
        _mjcf_checks(path)
        with native_stderr(chatter):
            model = pin.buildModelFromMJCF(str(path))
        _add_root_sites(model, path)
        return model, None
    except ConfigError:
        raise
    except ET.ParseError as exc:
        raise ConfigError(f"{path}: invalid XML: {exc}") from None
    except Exception as exc:  # Pinocchio's parsers raise plain RuntimeError/ValueError
        raise ConfigError(f"{path}: the model parser failed: {_first_line(''.join(chatter), str(exc))}") from None


def _unaligned_axis(jmodel):
    """The axis of an unaligned joint (the generic JointModel wrapper only has it after extract())."""
    return jmodel.axis if hasattr(jmodel, "axis") else jmodel.extract().axis


def _joint_axis(jmodel, name: str, where: str) -> tuple[str, np.ndarray]:
    short = jmodel.shortname()
    if short in _REVOLUTE:
        return "revolute", np.array(_REVOLUTE[short], float)
    if short in _UNBOUNDED:
        return "revolute", np.array(_UNBOUNDED[short], float)
    if short in _PRISMATIC:
        return "prismatic", np.array(_PRISMATIC[short], float)
    if short in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"):
        return "revolute", _snap(np.asarray(_unaligned_axis(jmodel), float))
    if short == "JointModelPrismaticUnaligned":
        return "prismatic", _snap(np.asarray(_unaligned_axis(jmodel), float))
    raise ConfigError(f"{where}: joint '{name}': unsupported joint type {short.replace('JointModel', '')}")


def _floating_root(model) -> list[int]:
    """Joint ids of a floating root in the file: a free flyer or a composite (slide-slide-hinge) root."""
    top = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    if len(top) == 1:
        short = model.joints[top[0]].shortname()
        if short in ("JointModelFreeFlyer", "JointModelComposite", "JointModelPlanar"):
            return top
    return []


def _frame_id(model, name: str):
    import pinocchio as pin

    for ftype in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT):
        if model.existFrame(name, ftype):
            return model.getFrameId(name, ftype)
    return None


def reduced_pinocchio_model(config: RobotConfig):
    """The Pinocchio model with locked joints and a file's floating root merged away.

    Returns (model, file_order) where file_order maps URDF joint names to their position
    in the file (None for MJCF, whose parser already follows the file order).
    """
    import pinocchio as pin

    where = str(config.path)
    model, order = _load_pinocchio(config.model_path)
    names = list(model.names)
    lock_ids = list(_floating_root(model))
    q_ref = pin.neutral(model)
    for jname, value in config.locked.items():
        if jname not in names:
            raise ConfigError(f"{where}: key 'locked.{shown_key(jname)}': no joint '{shown_key(jname)}' in {config.model_path.name}")
        jid = names.index(jname)
        jm = model.joints[jid]
        kind, _ = _joint_axis(jm, jname, str(config.model_path))
        if jm.nq == 2:  # unbounded revolute: (cos, sin)
            q_ref[jm.idx_q:jm.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            q_ref[jm.idx_q] = value
        lock_ids.append(jid)
    if lock_ids:
        model = pin.buildReducedModel(model, sorted(lock_ids), q_ref)
    return model, order


def _theta_order(model, file_order: dict[str, int] | None) -> list[int]:
    """Pinocchio joint ids of theta: depth-first from the file's root, children in file order."""
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        children.setdefault(model.parents[j], []).append(j)
    if file_order is not None:
        for kids in children.values():
            kids.sort(key=lambda j: file_order.get(model.names[j], 1 << 30))
    out: list[int] = []
    stack = list(reversed(children.get(0, [])))
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed(children.get(j, [])))
    return out


def _check_inertia(model, jid: int, where: str) -> None:
    inertia = model.inertias[jid]
    label = next((f.name for f in model.frames if f.parentJoint == jid and str(f.type).endswith("BODY")), model.names[jid])
    if not inertia.mass > 0.0:
        raise ConfigError(f"{where}: body '{label}': mass must be positive, got {inertia.mass!r}")
    eig = np.linalg.eigvalsh(0.5 * (inertia.inertia + inertia.inertia.T))
    if not eig[0] > 0.0:
        raise ConfigError(f"{where}: body '{label}': rotational inertia is not positive definite (eigenvalues {eig.round(12).tolist()})")


def build_tree(config: RobotConfig, joint_order: tuple[str, ...] | list[str] | None = None) -> Tree:
    """Parse, validate and re-root the model of `config` at its support frame.

    theta is in the model file's depth-first order, or in `joint_order` (joint names, a permutation
    of theta's) when given: the model rooted at the second foot takes the first one's order.
    """
    where = str(config.path)
    mpath = str(config.model_path)
    model, file_order = reduced_pinocchio_model(config)
    if model.njoints <= 1:
        raise ConfigError(f"{mpath}: no moving joint left after locking")

    theta_ids = _theta_order(model, file_order)
    if joint_order is not None:
        by_name = {model.names[j]: j for j in theta_ids}
        if sorted(by_name) != sorted(joint_order):
            raise ConfigError(f"{where}: the joints of the model rooted at '{config.support_frame}' are not "
                              f"those of the other support's theta")
        theta_ids = [by_name[n] for n in joint_order]
    joints = []
    kinds, axes = {}, {}
    check_c_text(config.model_path.name, where, "key 'model': file name")
    for jid in theta_ids:
        jm = model.joints[jid]
        check_c_text(model.names[jid], mpath, "joint")
        kinds[jid], axes[jid] = _joint_axis(jm, model.names[jid], mpath)
        _check_inertia(model, jid, mpath)
        lo, hi = -np.inf, np.inf
        if jm.nq == 1:
            lo, hi = float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q])
            if lo > hi:
                raise ConfigError(f"{mpath}: joint '{model.names[jid]}': reversed limits (lower {lo!r} > upper {hi!r})")
        joints.append(JointInfo(model.names[jid], kinds[jid], lo, hi))
    theta_index = {jid: k for k, jid in enumerate(theta_ids)}
    for jname in config.posture:
        if jname not in [j.name for j in joints]:
            raise ConfigError(f"{where}: key 'posture.{shown_key(jname)}': no joint '{shown_key(jname)}' in theta")

    def frame(name: str, key: str) -> tuple[int, Pose]:
        fid = _frame_id(model, name)
        if fid is None:
            raise ConfigError(f"{where}: key '{key}': no frame '{name}' in {config.model_path.name}")
        f = model.frames[fid]
        return int(f.parentJoint), Pose.from_se3(f.placement)

    s_joint, s_pose = frame(config.support_frame, "support_frame")
    s_pose = s_pose * Pose(np.eye(3), np.asarray(config.support_offset, float))

    # Re-root: E[j] is the pose of body j's old frame in its new frame.
    new_parent = {j: int(model.parents[j]) for j in range(model.njoints)}
    new_placement = {j: Pose.from_se3(model.jointPlacements[j]) for j in range(1, model.njoints)}
    new_axis = {j: axes.get(j) for j in range(1, model.njoints)}
    joint_of = {j: j for j in range(1, model.njoints)}  # body -> pinocchio joint that moves it
    E = {j: Pose.identity() for j in range(model.njoints)}
    E[s_joint] = s_pose.inverse()
    new_parent[s_joint] = -1
    joint_of[s_joint] = None
    path = [s_joint]
    while path[-1] != 0:
        path.append(int(model.parents[path[-1]]))
    for child, parent in zip(path[:-1], path[1:]):
        # Old edge parent -> child, T = M exp(a q). Reversed: T_child,parent = exp(-a q) M^-1.
        M = Pose.from_se3(model.jointPlacements[child])
        new_parent[parent] = child
        new_placement[parent] = E[child]
        new_axis[parent] = -axes[child]
        joint_of[parent] = child
        E[parent] = M.inverse()
    for j in range(1, model.njoints):
        if j not in path:
            new_placement[j] = E[new_parent[j]] * new_placement[j]

    # Topological order from the support body, children by Pinocchio id.
    kids: dict[int, list[int]] = {}
    for j in range(model.njoints):
        if new_parent[j] >= 0:
            kids.setdefault(new_parent[j], []).append(j)
    order, stack = [], [s_joint]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(sorted(kids.get(j, []), reverse=True))
    index = {j: k for k, j in enumerate(order)}

    def body_name(j: int) -> str:
        return next((f.name for f in model.frames if f.parentJoint == j and str(f.type).endswith("BODY")), model.names[j])

    bodies = []
    for j in order:
        inertia = model.inertias[j]
        e = E[j]
        moved_by = joint_of[j]
        bodies.append(Body(
            name=body_name(j),
            parent=index[new_parent[j]] if new_parent[j] >= 0 else -1,
            joint=theta_index[moved_by] if moved_by is not None else -1,
            kind=kinds[moved_by] if moved_by is not None else "root",
            placement=new_placement[j] if moved_by is not None else Pose.identity(),
            axis=new_axis[j] if moved_by is not None else np.zeros(3),
            mass=float(inertia.mass),
            com=_snap(e.R @ inertia.lever + e.p),
            inertia=e.R @ inertia.inertia @ e.R.T,
        ))

    def tree_frame(name: str, key: str) -> Frame:
        j, pose = frame(name, key)
        return Frame(name, index[j], E[j] * pose)

    support = Frame(config.support_frame, index[s_joint], Pose.identity())
    if config.base_frame == config.support_frame:
        raise ConfigError(f"{where}: key 'base_frame': '{config.base_frame}' is the support frame itself; "
                          f"B must be the hip, joints away from the foot")
    base = tree_frame(config.base_frame, "base_frame")
    extremities, chains = {}, {}
    for i, ext in enumerate(config.extremities):
        key = f"extremity[{i}].frame"
        fr = tree_frame(ext.frame, key)
        fr = Frame(fr.name, fr.body, fr.pose * Pose(np.eye(3), np.asarray(ext.offset, float)))
        chain = []
        b = fr.body
        while b != base.body:
            if bodies[b].parent < 0:
                raise ConfigError(
                    f"{where}: key '{key}': the chain from base '{config.base_frame}' to '{ext.frame}' "
                    f"passes through the support chain to '{config.support_frame}'")
            chain.append(b)
            b = bodies[b].parent
        if not chain:
            raise ConfigError(f"{where}: key '{key}': '{ext.frame}' is rigidly attached to base '{config.base_frame}': no joint moves it")
        extremities[ext.name] = fr
        chains[ext.name] = tuple(reversed(chain))
    sole, sole_source = config.sole, "config [sole]"
    if sole is None:
        sole, why = sole_from_geometry(config)
        sole_source = "collision geometry of the support link" if sole is not None else f"none: {why}"
    second_sole = config.second_sole if config.second_sole is not None else (
        sole.mirrored() if config.second_foot is not None and sole is not None else None)
    stance = Stance(sole, sole_source, config.second_foot, second_sole)
    tree = Tree(tuple(bodies), tuple(joints), support, base, extremities, chains, stance)
    if config.planar:
        check_planar(tree, where)
    if config.posture:
        posture = {j.name: config.posture.get(j.name, 0.0) for j in joints}
    else:
        second = next((e for e in config.extremities if e.name == config.second_foot), None)
        posture = solve_posture(config, tree, model, _frame_id(model, config.support_frame),
                                None if second is None else _frame_id(model, second.frame),
                                None if second is None else second.offset)
    return dataclasses.replace(tree, stance=dataclasses.replace(stance, posture=posture, posture_solved=not config.posture))


def check_support_chain(tree: Tree, config: RobotConfig) -> None:
    """The controller solves eq. 19 for the support leg's accelerations: the chain S -> B needs at
    least as many joints as a wrench has rows (nt), or D21_RF cannot be invertible."""
    nt = 3 if config.planar else 6
    n, b = 0, tree.base.body
    while tree.bodies[b].parent >= 0:
        n, b = n + 1, tree.bodies[b].parent
    if n < nt:
        raise ConfigError(f"{config.path}: key 'base_frame': the support chain '{config.support_frame}' -> "
                          f"'{config.base_frame}' has {n} joint{'s' if n != 1 else ''}, fewer than the {nt} rows of "
                          f"eq. 19 (D21_RF must be invertible)")


def _about_y(R: np.ndarray, tol: float = 1e-12) -> bool:
    """True if R is a rotation about y (it leaves the x-z plane in place)."""
    R = np.asarray(R, float)
    return abs(R[1, 1] - 1.0) <= tol and max(abs(R[0, 1]), abs(R[1, 0]), abs(R[1, 2]), abs(R[2, 1])) <= tol


def check_planar(tree: Tree, where: str, tol: float = 1e-12) -> None:
    """A sagittal model (planar = true) must move in the x-z plane of S: every placement rotated
    about y only, hinges about +-y, slides in the plane, B's axes in the plane. Else one line
    naming the joint or frame: the derivation keeps rows (x, z, pitch) and would be wrong."""
    hint = "a sagittal model (planar = true) moves in the x-z plane of S; set planar = false for a 3D model"
    for b in tree.bodies:
        if b.parent < 0:
            continue
        jname = tree.joints[b.joint].name
        axis = np.round(np.asarray(b.axis, float), 6).tolist()
        if not _about_y(b.placement.R, tol):
            raise ConfigError(f"{where}: key 'planar': joint '{jname}': its placement rotates out of the x-z plane; {hint}")
        if b.kind == "revolute" and not (abs(abs(b.axis[1]) - 1.0) <= tol and abs(b.axis[0]) <= tol and abs(b.axis[2]) <= tol):
            raise ConfigError(f"{where}: key 'planar': joint '{jname}': hinge axis {axis} is not +-y; {hint}")
        if b.kind == "prismatic" and abs(b.axis[1]) > tol:
            raise ConfigError(f"{where}: key 'planar': joint '{jname}': slide axis {axis} leaves the x-z plane; {hint}")
    if not _about_y(tree.base.pose.R, tol):
        raise ConfigError(f"{where}: key 'planar': base frame '{tree.base.name}' is not rotated about y only; {hint}")
