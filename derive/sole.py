"""The support sole from the support link's collision geometry, when the config has no [sole].

The footprint is the set of the geometry's lowest points (within FOOTPRINT_TOL of the lowest one)
in the sole frame S (support_frame moved by support_offset): its x-y bounding rectangle is the sole
of eqs. 7-8. Boxes give their corners, cylinders and capsules points around their rims and end
spheres, meshes their vertices (any file coal loads: STL, OBJ, ...). A sphere, a point or a
line has no area and gives no sole.
"""

from __future__ import annotations

import numpy as np

from ..conventions import Sole
from .config import ConfigError, RobotConfig, check_sole, erd_share_dir
from .native import native_stderr

FOOTPRINT_TOL = 0.005   # m above the lowest point that still touches a flat floor
MIN_SIDE = 0.01         # m: a narrower footprint is a contact point or a line, not a sole
_RIM = 64               # points around a circle


def _shape_points(geom) -> np.ndarray | None:
    """Points (N, 3) of a coal shape in its own frame whose convex hull is the shape (None: not handled)."""
    kind = type(geom).__name__
    t = np.linspace(0.0, 2.0 * np.pi, _RIM, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
    if kind == "Box":
        h = np.asarray(geom.halfSide, float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if kind == "Sphere":
        return np.array([[0.0, 0.0, -geom.radius]])
    if kind in ("Cylinder", "Cone"):
        top = geom.radius * ring + [0.0, 0.0, geom.halfLength]
        return np.vstack([top, geom.radius * ring - [0.0, 0.0, geom.halfLength]]) if kind == "Cylinder" else \
            np.vstack([[[0.0, 0.0, geom.halfLength]], geom.radius * ring - [0.0, 0.0, geom.halfLength]])
    if kind == "Capsule":
        u = np.stack(np.meshgrid(t, np.linspace(-np.pi / 2, np.pi / 2, 17)), axis=-1).reshape(-1, 2)
        ball = geom.radius * np.stack([np.cos(u[:, 1]) * np.cos(u[:, 0]), np.cos(u[:, 1]) * np.sin(u[:, 0]), np.sin(u[:, 1])], axis=1)
        return np.vstack([ball + [0.0, 0.0, geom.halfLength], ball - [0.0, 0.0, geom.halfLength]])
    if hasattr(geom, "vertices"):
        v = np.asarray(geom.vertices(), float)
        return v.reshape(-1, 3) if v.size else None
    return None


def _geometry(config: RobotConfig, model):
    """Pinocchio's collision GeometryModel of the config's model file (None if it cannot be loaded)."""
    import pinocchio as pin

    path = str(config.model_path)
    chatter: list[str] = []
    try:
        with native_stderr(chatter):
            if config.model_path.suffix.lower() == ".urdf":
                dirs = [str(config.model_path.parent), str(erd_share_dir().parent.parent)]
                return pin.buildGeomFromUrdf(model, path, pin.GeometryType.COLLISION, package_dirs=dirs)
            return pin.buildGeomFromMJCF(model, path, pin.GeometryType.COLLISION)
    except Exception:   # a parser or mesh loader refusing: no usable geometry
        return None


def sole_from_geometry(config: RobotConfig) -> tuple[Sole | None, str]:
    """(the sole rectangle around RF, '') from the collision geometry of the support link, or
    (None, why not)."""
    import pinocchio as pin

    chatter: list[str] = []
    with native_stderr(chatter):
        model = (pin.buildModelFromUrdf(str(config.model_path)) if config.model_path.suffix.lower() == ".urdf"
                 else pin.buildModelFromMJCF(str(config.model_path)))
    geom = _geometry(config, model)
    if not model.existFrame(config.support_frame):
        return None, f"no frame '{config.support_frame}' in the full model"
    frame = model.frames[model.getFrameId(config.support_frame)]
    S = frame.placement * pin.SE3(np.eye(3), np.asarray(config.support_offset, float))
    pts = []
    for go in (geom.geometryObjects if geom is not None else []):
        if go.parentJoint != frame.parentJoint:
            continue
        local = _shape_points(go.geometry)
        if local is None:
            continue
        X = S.inverse() * go.placement
        pts.append(local @ X.rotation.T + X.translation)
    link = model.names[frame.parentJoint] if frame.parentJoint else "the root"
    if not pts:
        return None, f"the link moved by '{link}' has no collision geometry ifpc can read"
    p = np.vstack(pts)
    low = p[p[:, 2] <= p[:, 2].min() + FOOTPRINT_TOL]
    (x0, y0), (x1, y1) = low[:, :2].min(axis=0), low[:, :2].max(axis=0)
    if x1 - x0 < MIN_SIDE or y1 - y0 < MIN_SIDE:
        return None, (f"the lowest points of the collision geometry of the link moved by '{link}' span "
                      f"{x1 - x0:.3f} x {y1 - y0:.3f} m: a point or a line, not a sole")
    sole = Sole(x_front=float(x1), x_back=float(x0), y_left=float(y1), y_right=float(y0))
    try:
        check_sole(sole, str(config.path), "sole")
    except ConfigError:
        return None, (f"the footprint of the support link's collision geometry (x {x0:.3f}..{x1:.3f}, "
                      f"y {y0:.3f}..{y1:.3f} m) does not contain RF")
    return sole, ""
