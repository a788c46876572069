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
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ifpc.conventions import G0, PLANAR_ROWS, zmp_from_wrench
from ifpc.sim.convert import spatial_rotlin_to_linang

__all__ = ["contact_wrench", "contact_wrenches", "ft_wrench", "foot_ft_wrench", "zmp", "planar", "State", "state",
           "foot_pose", "tilt_deg"]


def cross3(a, b) -> np.ndarray:
    """a x b for 3-vectors (np.cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def planar(v6) -> np.ndarray:
    """(x, z, pitch) rows of a 6D vector (linear first)."""
    return np.asarray(v6, dtype=float)[..., PLANAR_ROWS]


def _moved(f, t_about_p, p, ref):
    """Torque about ``ref`` of a wrench (f, t) given about ``p``."""
    return t_about_p + cross3(p - ref, f)


def contact_wrenches(world, point=None) -> dict:
    """Ground wrench (6,) under each foot (by foot name) from MuJoCo's contact forces, about ``point``
    (default RF: the support site), world = S axes; one pass over the contacts."""
    m, d = world.model, world.data
    ref = d.site_xpos[world.support.site] if point is None else np.asarray(point, dtype=float)
    by_geom = {f.sole_geom: f.name for f in world.feet}
    out = {f.name: np.zeros(6) for f in world.feet}
    floor = world.floor_geom
    buf = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 == floor and g2 in by_geom:
            sign, foot = 1.0, by_geom[g2]   # the contact force acts on geom2 along +normal (geom1 -> geom2)
        elif g2 == floor and g1 in by_geom:
            sign, foot = -1.0, by_geom[g1]
        else:
            continue
        if c.efc_address < 0:
            continue
        mujoco.mj_contactForce(m, d, i, buf)
        frame = c.frame.reshape(3, 3)  # rows: normal, tangent 1, tangent 2
        f = sign * (frame.T @ buf[:3])
        t = sign * (frame.T @ buf[3:])
        w = out[foot]
        w[:3] += f
        w[3:] += _moved(f, t, c.pos, ref)
    return out


def contact_wrench(world, point=None, feet=None) -> np.ndarray:
    """Ground wrench on the robot (6,) about ``point`` (default RF: the support site) in world = S axes.

    Sums every active contact between the floor and the soles of ``feet`` (default all).
    """
    per = contact_wrenches(world, point)
    names = [f.name for f in (world.feet if feet is None else feet)]
    return sum((per[n] for n in names), np.zeros(6))


def foot_ft_wrench(world, foot, point=None) -> np.ndarray:
    """Ground wrench under one foot from its ankle force/torque sensor, about ``point`` (default RF).

    MuJoCo's ``force``/``torque`` sensors give the wrench the parent applies to the
    foot subtree, in the sensor site's frame, about the site.  Standing foot
    (zero acceleration): ground = -parent - gravity of the mass below the sensor,
    which is compensated statically with its known mass and CoM.
    """
    d = world.data
    ref = d.site_xpos[world.support.site] if point is None else np.asarray(point, dtype=float)
    R = d.site_xmat[foot.ft_site].reshape(3, 3)
    p = d.site_xpos[foot.ft_site]
    f_par = R @ d.sensordata[foot.force_adr:foot.force_adr + 3]
    t_par = R @ d.sensordata[foot.torque_adr:foot.torque_adr + 3]
    c = d.subtree_com[foot.ft_body]
    w_grav = np.array([0.0, 0.0, foot.subtree_mass * G0])  # minus the weight: m g e_z
    f = -f_par + w_grav
    t = -_moved(f_par, t_par, p, ref) + cross3(c - ref, w_grav)
    return np.concatenate([f, t])


def ft_wrench(world, point=None, feet=None) -> np.ndarray:
    """Sum of :func:`foot_ft_wrench` over ``feet`` (default all)."""
    return sum((foot_ft_wrench(world, f, point) for f in (world.feet if feet is None else feet)), np.zeros(6))


def zmp(wrench, min_fz: float = 1e-6) -> np.ndarray:
    """ZMP (x, y) relative to the wrench's reference point: x = -ty/fz, y = tx/fz (eq. 6; NaN without
    contact, f_z <= min_fz)."""
    w = np.asarray(wrench, dtype=float)
    if w[2] <= min_fz:
        return np.array([np.nan, np.nan])
    return zmp_from_wrench(w)


def foot_pose(world, foot) -> tuple[np.ndarray, np.ndarray]:
    """World pose (R, p) of a foot's sole frame."""
    d = world.data
    return d.site_xmat[foot.site].reshape(3, 3).copy(), d.site_xpos[foot.site].copy()


def tilt_deg(R) -> float:
    """Angle (deg) between a frame's z axis and the vertical."""
    return float(np.degrees(np.arccos(np.clip(np.asarray(R)[2, 2], -1.0, 1.0))))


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
    """Measured state (needs ``mj_forward``/``mj_step`` to have run; subtree velocities are computed here)."""
    m, d = world.model, world.data
    theta = d.qpos[world.theta_qadr].copy()
    dtheta = d.qvel[world.theta_dadr].copy()
    b = world.base_body
    T = np.eye(4)
    T[:3, :3] = d.xmat[b].reshape(3, 3)
    T[:3, 3] = d.xpos[b]
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
    mujoco.mj_subtreeVel(m, d)
    r = world.root_body
    com = d.subtree_com[r].copy()
    vcom = d.subtree_linvel[r].copy()
    lin = world.mass * vcom
    ang = cross3(com, lin) + d.subtree_angmom[r]
    return State(theta, dtheta, T, spatial_rotlin_to_linang(v), com, vcom, np.concatenate([lin, ang]))

