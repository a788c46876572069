"""Load a robot model file (URDF or MJCF) into MuJoCo through ``mujoco.MjSpec``.

Used by the MuJoCo cross-check of the model terms (:mod:`ifpc.sim.mjcheck`) and
by the simulation harness.  Only the spec is built here; callers compile it
(``spec.compile()``) and may still edit it before doing so.

URDF files are cleaned before MuJoCo sees them:

* ``package://`` mesh paths become absolute paths (the package is resolved
  against the example-robot-data share folder and the URDF's own folders);
* every mesh ``<collision>`` is dropped (MuJoCo cannot read the DAE meshes,
  and only ``<inertial>`` matters for the model terms); primitive collision
  shapes (box, cylinder, sphere) are kept;
* every ``<visual>`` element is dropped, except with ``visuals=True`` (for a
  video) those MuJoCo can build: primitive shapes and existing STL / OBJ / MSH
  mesh files (a DAE visual is dropped).  MuJoCo's URDF parser makes them
  non-colliding geoms (contype = conaffinity = 0) of the visual group 1;
* a ``<mujoco><compiler .../></mujoco>`` block is added with
  ``discardvisual="true"`` (``"false"`` with ``visuals=True``),
  ``strippath="false" fusestatic="false"`` (fixed-joint
  links stay bodies, so names such as ``right_sole_link`` exist) and
  ``inertiafromgeom="false"`` (masses and inertias come only from
  ``<inertial>``, never from collision or visual geometry).
"""

from __future__ import annotations

import os
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from ifpc.derive.config import ConfigError
from ifpc.sim.convert import FREE_JOINT

__all__ = ["load_spec", "frame_pose", "clean_urdf", "ROOT_KINDS", "PLANAR_ROOT_JOINTS"]

ROOT_KINDS = ("free", "planar", "fixed")
#: Names and (type, axis) of the planar root joints, in qpos order.
PLANAR_ROOT_JOINTS = (
    ("root_x", mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
    ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 0.0, 1.0)),
    ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, (0.0, 1.0, 0.0)),
)
_PRIMITIVE_GEOMETRY = {"box", "cylinder", "sphere"}
#: mesh files MuJoCo reads (not DAE)
_MESH_SUFFIXES = {".stl", ".obj", ".msh"}
_PACKAGE_PREFIX = "package://"


# --------------------------------------------------------------------------- URDF


def _share_dirs(urdf_path: Path) -> list[Path]:
    """Folders that may hold ROS packages (``<share>/<package>``)."""
    dirs: list[Path] = []
    for key in ("purelib", "platlib"):
        dirs.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share")
    for var in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        for entry in os.environ.get(var, "").split(os.pathsep):
            if entry:
                dirs.append(Path(entry))
                dirs.append(Path(entry) / "share")
    # the URDF's own ancestors: .../share/example-robot-data/robots/talos_data/robots/x.urdf
    dirs.extend(urdf_path.parents)
    seen: set[Path] = set()
    out = []
    for d in dirs:
        if d not in seen:
            seen.add(d)
            out.append(d)
    return out


def _resolve_package_uri(uri: str, urdf_path: Path) -> str:
    """Absolute path of a ``package://<package>/<rest>`` URI.

    Candidates, first existing wins: ``<share>/<package>/<rest>``,
    ``<share>/example-robot-data/robots/<package>/<rest>`` for every share
    folder, then the URDF folder's ancestors named ``<package>``.  If none
    exists the first candidate is returned (a visual whose mesh file does not
    exist is dropped; mesh collisions are dropped anyway).
    """
    rest = uri[len(_PACKAGE_PREFIX):]
    package, _, relative = rest.partition("/")
    candidates: list[Path] = []
    for share in _share_dirs(urdf_path):
        candidates.append(share / package / relative)
        candidates.append(share / "example-robot-data" / "robots" / package / relative)
    for parent in urdf_path.parents:
        if parent.name == package:
            candidates.append(parent / relative)
    for cand in candidates:
        if cand.exists():
            return str(cand.resolve())
    return str(candidates[0])


def _shapes(element: ET.Element) -> list[ET.Element]:
    """The geometry shapes of a ``<visual>`` or ``<collision>`` element."""
    geometry = element.find("geometry")
    return [] if geometry is None else list(geometry)


def _primitive(element: ET.Element) -> bool:
    """Whether the element's geometry is made of primitive shapes only."""
    shapes = _shapes(element)
    return bool(shapes) and all(s.tag in _PRIMITIVE_GEOMETRY for s in shapes)


def _loadable_mesh(shape: ET.Element) -> bool:
    """Whether the shape is a mesh whose (resolved) file MuJoCo can read."""
    fname = Path(shape.get("filename", ""))
    return shape.tag == "mesh" and fname.suffix.lower() in _MESH_SUFFIXES and fname.is_file()


def _loadable(element: ET.Element) -> bool:
    """Whether MuJoCo can build every shape of the element (primitives, STL / OBJ / MSH meshes)."""
    shapes = _shapes(element)
    return bool(shapes) and all(s.tag in _PRIMITIVE_GEOMETRY or _loadable_mesh(s) for s in shapes)


def clean_urdf(urdf_path: str | os.PathLike, *, visuals: bool = False) -> str:
    """The URDF text MuJoCo is given (see the module docstring); ``visuals`` keeps the loadable visuals."""
    urdf_path = Path(urdf_path).resolve()
    tree = ET.parse(urdf_path)
    robot = tree.getroot()
    if robot.tag != "robot":
        raise ValueError(f"{urdf_path}: root element is <{robot.tag}>, not <robot>")

    # resolve every mesh filename (the visuals kept with visuals=True need them)
    for mesh in robot.iter("mesh"):
        fname = mesh.get("filename", "")
        if fname.startswith(_PACKAGE_PREFIX):
            mesh.set("filename", _resolve_package_uri(fname, urdf_path))
        elif fname.startswith("file://"):
            mesh.set("filename", fname[len("file://"):])
        elif fname and not os.path.isabs(fname):
            mesh.set("filename", str((urdf_path.parent / fname).resolve()))

    for link in robot.findall("link"):
        for visual in link.findall("visual"):
            if not (visuals and _loadable(visual)):
                link.remove(visual)
        for collision in link.findall("collision"):
            if not _primitive(collision):
                link.remove(collision)

    for old in robot.findall("mujoco"):
        robot.remove(old)
    mj = ET.SubElement(robot, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        {
            "discardvisual": "false" if visuals else "true",
            "strippath": "false",
            "fusestatic": "false",
            "inertiafromgeom": "false",
            "balanceinertia": "false",
            "boundmass": "0",
            "boundinertia": "0",
        },
    )
    return ET.tostring(robot, encoding="unicode")


def _load_urdf(path: Path, visuals: bool) -> mujoco.MjSpec:
    text = clean_urdf(path, visuals=visuals)
    # from_file on a temporary copy (rather than from_string) keeps any relative
    # asset resolution anchored in a real folder; all paths are absolute anyway.
    with tempfile.TemporaryDirectory(prefix="ifpc_urdf_") as tmp:
        tmp_file = Path(tmp) / (path.stem + ".urdf")
        tmp_file.write_text(text)
        spec = mujoco.MjSpec.from_file(str(tmp_file))
    return spec


# --------------------------------------------------------------------------- root


def _top_body(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    top = spec.worldbody.first_body()
    if top is None:
        raise ValueError("model has no body under the world body")
    return top


def _axis_is(joint, axis) -> bool:
    a = np.asarray(joint.axis, dtype=float)
    n = np.linalg.norm(a)
    return n > 0 and np.allclose(a / n, axis, atol=1e-12)


def _root_joints(body: mujoco.MjsBody) -> list:
    """The top body's root joints: a free joint, or the planar slide-x/slide-z/hinge-y triple."""
    joints = list(body.joints)
    free = [j for j in joints if int(j.type) == FREE_JOINT]
    if free:
        return free
    planar = []
    for _, jtype, axis in PLANAR_ROOT_JOINTS:
        match = [j for j in joints if int(j.type) == int(jtype) and _axis_is(j, axis) and all(j is not k for k in planar)]
        if not match:
            return []
        planar.append(match[0])
    return planar


def _add_root(spec: mujoco.MjSpec, root: str) -> None:
    top = _top_body(spec)
    if root == "fixed":
        return
    if top.first_joint() is not None:
        names = [j.name for j in top.joints]
        raise ValueError(f"cannot add a {root} root: the top body {top.name!r} already has joints {names}")
    if root == "free":
        top.add_freejoint()
    else:
        # a body's joints are kept in insertion order, which is the qpos order
        for name, jtype, axis in PLANAR_ROOT_JOINTS:
            top.add_joint(name=name, type=jtype, axis=list(axis))


# --------------------------------------------------------------------------- API


def load_spec(model_path: str | os.PathLike, *, root: str = "free", visuals: bool = False) -> mujoco.MjSpec:
    """An ``MjSpec`` of the robot with the requested root.

    ``root="free"`` adds a free joint to the top body, ``"planar"`` adds slide-x,
    slide-z, hinge-y joints named ``root_x``, ``root_z``, ``root_pitch``,
    ``"fixed"`` adds nothing.  An MJCF file's own root joints (a free joint, or
    the planar triple on the top body) are deleted first.  Joint names are those
    of the model file.  ``visuals=True`` keeps a URDF's loadable visuals (see
    :func:`clean_urdf`; loading the meshes takes time); an MJCF file keeps its
    geoms either way.
    """
    if root not in ROOT_KINDS:
        raise ValueError(f"root must be one of {ROOT_KINDS}, got {root!r}")
    path = Path(model_path)
    if not path.is_file():
        raise FileNotFoundError(path)
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        spec = _load_urdf(path, visuals)
    elif suffix in (".xml", ".mjcf"):
        spec = mujoco.MjSpec.from_file(str(path))
        for joint in _root_joints(_top_body(spec)):
            spec.delete(joint)
    else:
        # sniff the root element
        root_tag = ET.parse(path).getroot().tag
        if root_tag == "robot":
            spec = _load_urdf(path, visuals)
        elif root_tag == "mujoco":
            spec = mujoco.MjSpec.from_file(str(path))
            for joint in _root_joints(_top_body(spec)):
                spec.delete(joint)
        else:
            raise ValueError(f"{path}: neither URDF (<robot>) nor MJCF (<mujoco>)")
    # never let the free body's frame be moved onto its inertial frame
    spec.compiler.alignfree = False
    _add_root(spec, root)
    return spec


def frame_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> tuple[np.ndarray, np.ndarray]:
    """World pose ``(R, p)`` of the body or site called ``name`` (after kinematics ran)."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid >= 0:
        return data.xmat[bid].reshape(3, 3).copy(), data.xpos[bid].copy()
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if sid >= 0:
        return data.site_xmat[sid].reshape(3, 3).copy(), data.site_xpos[sid].copy()
    raise ValueError(f"no body or site named {name!r} in the MuJoCo model")


class ModelRejected(ConfigError):
    """MuJoCo's compiler refused a model file that Pinocchio accepted: one line naming the element and the complaint."""


def mujoco_complaint(model_path: Path, exc: Exception) -> str:
    """MuJoCo's compiler error on a model file as one line: the complaint and the element it names."""
    lines = [" ".join(line.split()) for line in str(exc).splitlines() if line.strip()]
    lines = [line[len("XML Error: "):] if line.startswith("XML Error: ") else line for line in lines]
    return f"{model_path}: MuJoCo rejects the model: {'; '.join(lines) or type(exc).__name__}"


def compile_spec(spec: mujoco.MjSpec, model_path) -> mujoco.MjModel:
    """spec.compile(), a compiler error raised as ModelRejected (one line)."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelRejected(mujoco_complaint(Path(model_path), exc)) from None
