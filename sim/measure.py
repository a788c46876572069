"""Measured signals of the simulated robot, as its sensors (or an observer with MuJoCo's full state) see them.

Frames: the world frame IS S, the support sole frame where it started (``World.place``
puts S at the origin with identity orientation before a run).  Wrenches are
``(fx, fy, fz, tx, ty, tz)``, linear first, about RF (the current position of the
support sole frame's origin, which stays at the origin while the foot neither
tilts nor slips), in S axes.  Planar projections keep rows (x, z, pitch).

* :func:`contact_wrench`: the ground wrench from MuJoCo's contact forces, every
  contact between the floor and a sole, moved to RF.
* :func:`ft_wrench`: the same wrench as a 6-axis force/torque sensor at the ankle
  gives it (MuJoCo ``force``/``torque`` sensors on the ankle site), after the
  usual static compensation of the mass below the sensor.
* :func:`zmp`: ``x = -ty/fz``, ``y = tx/fz`` relative to RF.
* :func:`state`: theta, dtheta (generated joint order), base pose and twist, CoM.

Each is computed in C from MuJoCo's arrays (:mod:`ifpc.sim.native`, ``sim/c/ifpc_sim.c``), one call per tick
for everything :meth:`ifpc.sim.harness.Harness.sample` reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifpc.conventions import PLANAR_ROWS
from ifpc.sim import native

__all__ = ["contact_wrench", "contact_wrenches", "ft_wrench", "zmp", "planar", "State", "state", "foot_pose", "tilt_deg"]


def planar(v6) -> np.ndarray:
    """(x, z, pitch) rows of a 6D vector (linear first)."""
    return np.asarray(v6, dtype=float)[..., PLANAR_ROWS]


def sample_plan(world) -> native.Plan:
    """The frame-less :mod:`ifpc.sim.native` plan of ``world`` (kept on the world, made again for another model)."""
    p = world.__dict__.get("_ifpc_plan")
    if p is None or p.model is not world.model:
        p = world.__dict__["_ifpc_plan"] = native.plan(world)
    return p


def contact_wrenches(world, point=None) -> dict:
    """Ground wrench (6,) under each foot (by foot name) from MuJoCo's contact forces, about ``point``
    (default RF: the support site), world = S axes.

    Every contact between the floor and a sole with constraint rows: its force and torque in its contact frame
    (rows: normal, tangent 1, tangent 2) from ``mj_contactForce``, rotated to S axes, the torque moved to
    ``point`` and summed per foot from zero in contact order (``sim/c/ifpc_sim.c``)."""
    p = sample_plan(world)
    out = native.sample(world, p, point)
    return {f.name: p.foot(out, k, "wrench") for k, f in enumerate(world.feet)}


def contact_wrench(world, point=None, feet=None) -> np.ndarray:
    """Ground wrench on the robot (6,) about ``point`` (default RF: the support site) in world = S axes.

    Sums every active contact between the floor and the soles of ``feet`` (default all).
    """
    per = contact_wrenches(world, point)
    names = [f.name for f in (world.feet if feet is None else feet)]
    return sum((per[n] for n in names), np.zeros(6))


def ft_wrench(world, point=None) -> np.ndarray:
    """Ground wrench under the feet from their ankle force/torque sensors, about ``point`` (default RF), summed in
    foot order.

    MuJoCo's ``force``/``torque`` sensors give the wrench the parent applies to the foot subtree, in the sensor
    site's frame, about the site.  Standing foot (zero acceleration): ground = -parent - gravity of the mass
    below the sensor, which is compensated statically with its known mass and CoM (``sim/c/ifpc_sim.c``).
    """
    p = sample_plan(world)
    return p.field(native.sample(world, p, point), "wrench_ft")


def zmp(wrench, min_fz: float = 1e-6) -> np.ndarray:
    """ZMP (x, y) relative to the wrench's reference point: x = -ty/fz, y = tx/fz (eq. 6; NaN without
    contact, f_z <= min_fz)."""
    return _zmp_of(np.asarray(wrench, dtype=float), min_fz)


def _zmp_of(w, min_fz: float = 1e-6) -> np.ndarray:
    """zmp of a wrench given as an array or a sequence of floats (ifpc.conventions.zmp_from_wrench of one wrench)."""
    fz = w[2]
    if fz <= min_fz:
        return np.array([np.nan, np.nan])
    return np.array([-w[4] / fz, w[3] / fz])


def foot_pose(world, foot) -> tuple[np.ndarray, np.ndarray]:
    """World pose (R, p) of a foot's sole frame."""
    d = world.data
    return d.site_xmat[foot.site].reshape(3, 3).copy(), d.site_xpos[foot.site].copy()


def tilt_deg(R) -> float:
    """Angle (deg) between a frame's z axis and the vertical."""
    return _tilt_of(float(R[2][2]))


def _tilts(c1: float, c2: float) -> tuple[float, float]:
    """(_tilt_of(c1), _tilt_of(c2)) through one arccos and one degrees on the pair (numpy's loops give each
    element what they give it alone)."""
    c1 = 1.0 if c1 > 1.0 else -1.0 if c1 < -1.0 else c1
    c2 = 1.0 if c2 > 1.0 else -1.0 if c2 < -1.0 else c2
    t1, t2 = np.degrees(np.arccos(np.array((c1, c2)))).tolist()
    return t1, t2


def _tilt_of(c: float) -> float:
    """tilt_deg of a frame whose R[2, 2] is ``c``."""
    c = 1.0 if c > 1.0 else -1.0 if c < -1.0 else c  # clipped to [-1, 1] (NaN stays NaN)
    return float(np.degrees(np.arccos(c)))


@dataclass
class State:
    """What the controller is given: the measured joint state and base pose, plus what the harness logs."""

    theta: np.ndarray       # (nj,) generated joint order
    dtheta: np.ndarray      # (nj,)
    base_pose: np.ndarray   # (4, 4) pose of B in S
    base_twist: np.ndarray  # (6,) velocity of B's origin and angular velocity, S axes
    com: np.ndarray         # (3,) CoM in S
    com_vel: np.ndarray     # (3,)
    momentum: np.ndarray    # (6,) (m dr_G ; r_G x m dr_G + L_G) about the origin of S, S axes


def state(world) -> State:
    """Measured state (needs ``mj_forward``/``mj_step`` to have run; runs ``mj_subtreeVel``)."""
    p = sample_plan(world)
    out = native.sample(world, p)
    return state_of(p, out)


def state_of(p: native.Plan, out: np.ndarray) -> State:
    """The :class:`State` of a sample ``out`` of plan ``p`` (views of it)."""
    h = p.head
    return State(out[h["theta"]], out[h["dtheta"]], out[h["base_pose"]].reshape(4, 4), out[h["base_twist"]],
                 out[h["com"]], out[h["com_vel"]], out[h["momentum"]])
