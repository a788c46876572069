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

from ifpc.conventions import G0, PLANAR_ROWS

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


def _sole_geoms(world) -> dict:
    """Foot index (in world.feet) of each sole geom id, cached on the world."""
    cached = world.__dict__.get("_ifpc_sole_geoms")
    if cached is None:
        cached = world.__dict__["_ifpc_sole_geoms"] = {int(f.sole_geom): k for k, f in enumerate(world.feet)}
    return cached


def contact_wrenches(world, point=None) -> dict:
    """Ground wrench (6,) under each foot (by foot name) from MuJoCo's contact forces, about ``point``
    (default RF: the support site), world = S axes; one pass over the contacts.

    Every contact between the floor and a sole with constraint rows: its force and torque in its contact frame
    (rows: normal, tangent 1, tangent 2) as ``mj_contactForce`` gives them (decoded here from ``efc_force`` for
    a pyramidal cone with condim 3, the same sums), rotated to S axes (one stacked product for all), the torque
    moved to ``point`` and summed per foot from zero in contact order."""
    return _contact_wrenches(world, point)[0]


def _contact_wrenches(world, point=None) -> tuple:
    """(contact_wrenches, their sum over the feet from zero in foot order as a list of 6 floats: the sum
    ``sum(per_foot.values(), np.zeros(6))`` to the bit)."""
    m, d = world.model, world.data
    ref = d.site_xpos[world.support.site] if point is None else np.asarray(point, dtype=float)
    feet = world.feet
    acc = [[0.0] * 6 for _ in feet]
    if d.ncon:
        con = d.contact
        # the floor-sole contacts, their signs, feet and constraint addresses depend only on the contacts' geoms and
        # addresses (and the model): kept per (geoms, addresses)
        key = (con.geom.tobytes(), con.efc_address.tobytes())
        cache = world.__dict__.setdefault("_ifpc_contact_sel", {})
        hit = cache.get(key)
        if hit is None:
            if len(cache) > 4096:
                cache.clear()
            hit = cache[key] = _contact_selection(world, con)
        sel, signs, which, adrs, condim3, groups = hit
        if adrs:
            torque = None
            if condim3 and m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL:
                # mju_decodePyramid: f_n = sum of the 4 pyramid forces (from 0), f_ti = (p_2i - p_2i+1) mu_i
                efc = d.efc_force.tolist()
                local = []
                for a, (mu1, mu2) in zip(adrs, con.friction[sel, :2].tolist()):
                    p0, p1, p2, p3 = efc[a:a + 4]
                    local.append((0.0 + p0 + p1 + p2 + p3, (p0 - p1) * mu1, (p2 - p3) * mu2))
                local = np.array(local)
            else:
                buf = np.zeros((len(adrs), 6))
                for j, i in enumerate(range(sel.stop) if isinstance(sel, slice) else sel):
                    mujoco.mj_contactForce(m, d, i, buf[j])
                local = buf[:, :3]
                if np.any(buf[:, 3:]):
                    torque = buf[:, 3:]
            frame_T = con.frame[sel].reshape(-1, 3, 3).transpose(0, 2, 1)
            f = np.matmul(frame_T, local[:, :, None]).reshape(-1, 3).tolist()
            rx, ry, rz = ref.tolist()
            if torque is None:
                # without contact torques (condim 3) the torque rows are frame^T 0 = +-0: adding them changes no sum
                # below (an accumulator starting at +0 never becomes -0), so they are left out
                pos = con.pos[sel].tolist()
                for k, rows in groups:  # foot by foot, its contacts in contact order: the same sums
                    w0 = w1 = w2 = w3 = w4 = w5 = 0.0
                    for j in rows:
                        sign = signs[j]
                        fx, fy, fz = f[j]
                        px, py, pz = pos[j]
                        fx, fy, fz = sign * fx, sign * fy, sign * fz
                        ax, ay, az = px - rx, py - ry, pz - rz
                        w0 += fx
                        w1 += fy
                        w2 += fz
                        w3 += ay * fz - az * fy
                        w4 += az * fx - ax * fz
                        w5 += ax * fy - ay * fx
                    acc[k] = [w0, w1, w2, w3, w4, w5]
            else:
                t = np.matmul(frame_T, torque[:, :, None]).reshape(-1, 3).tolist()
                for (px, py, pz), (fx, fy, fz), (tx, ty, tz), sign, k in zip(con.pos[sel].tolist(), f, t, signs, which):
                    fx, fy, fz = sign * fx, sign * fy, sign * fz
                    tx, ty, tz = sign * tx, sign * ty, sign * tz
                    ax, ay, az = px - rx, py - ry, pz - rz
                    w = acc[k]
                    w[0] += fx
                    w[1] += fy
                    w[2] += fz
                    w[3] += tx + (ay * fz - az * fy)
                    w[4] += ty + (az * fx - ax * fz)
                    w[5] += tz + (ax * fy - ay * fx)
    total = [0.0] * 6
    for w in acc:
        total = [x + y for x, y in zip(total, w)]
    return {f.name: np.array(acc[k]) for k, f in enumerate(feet)}, total


def _contact_selection(world, con) -> tuple:
    """(rows, signs, feet, constraint addresses, all of condim 3, per foot (foot index, its positions in the rows))
    of the floor-sole contacts of ``con`` with constraint rows, in contact order; rows a slice when they are every
    contact from the first."""
    by_geom = _sole_geoms(world)
    floor = world.floor_geom
    sel, signs, which, adrs = [], [], [], []
    for i, ((g1, g2), adr) in enumerate(zip(con.geom.tolist(), con.efc_address.tolist())):
        if g1 == floor and g2 in by_geom:
            sign, foot = 1.0, by_geom[g2]   # the contact force acts on geom2 along +normal (geom1 -> geom2)
        elif g2 == floor and g1 in by_geom:
            sign, foot = -1.0, by_geom[g1]
        else:
            continue
        if adr < 0:
            continue
        sel.append(i)
        signs.append(sign)
        which.append(foot)
        adrs.append(adr)
    condim3 = bool(sel) and all(x == 3 for x in con.dim[sel].tolist())
    if sel and len(sel) == sel[-1] + 1:  # every contact from the first (the usual case): slices, not copies
        sel = slice(0, len(sel))
    groups = [(k, [j for j, foot in enumerate(which) if foot == k]) for k in sorted(set(which))]
    return sel, signs, which, adrs, condim3, groups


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
    """Sum of :func:`foot_ft_wrench` over ``feet`` (default all): the same arithmetic, the rotations of every
    foot in one stacked product."""
    d = world.data
    feet = world.feet if feet is None else feet
    if not feet:
        return np.zeros(6)
    ref = d.site_xpos[world.support.site] if point is None else np.asarray(point, dtype=float)
    idx = _ft_index(world, feet)
    return np.array(_ft_acc(world, idx, d.site_xmat[idx["site"]].reshape(-1, 3, 3), d.site_xpos[idx["site"]].tolist(),
                            ref.tolist()))


def _ft_acc(world, idx, R, p, ref) -> list:
    """ft_wrench as a list of 6 floats, from the F/T sites' orientations R (nf, 3, 3), positions p and the point
    ref (lists)."""
    a = views(world)
    sens = a.sensordata
    # R f and R t of every foot in one stacked product: (2, nf) products (3, 3) @ (3, 1), as R @ each alone
    f_par, t_par = np.matmul(R, sens[idx["force_torque"]]).reshape(2, -1, 3).tolist()
    rx, ry, rz = ref
    acc = [0.0] * 6
    for (fx, fy, fz), (tx, ty, tz), (px, py, pz), (cx, cy, cz), (gx, gy, gz) in zip(
            f_par, t_par, p, a.subtree_com[idx["body"]].tolist(), idx["w_grav"]):
        # f = -f_par + w_grav; t = -(t_par + (p - ref) x f_par) + (c - ref) x w_grav  (foot_ft_wrench)
        ax, ay, az = px - rx, py - ry, pz - rz
        bx, by, bz = cx - rx, cy - ry, cz - rz
        w = (-fx + gx, -fy + gy, -fz + gz,
             -(tx + (ay * fz - az * fy)) + (by * gz - bz * gy),
             -(ty + (az * fx - ax * fz)) + (bz * gx - bx * gz),
             -(tz + (ax * fy - ay * fx)) + (bx * gy - by * gx))
        for i in range(6):
            acc[i] += w[i]
    return acc


def _ft_index(world, feet) -> dict:
    """The F/T sites, sensor addresses, bodies and compensated weights of ``feet``, cached on the world."""
    cache = world.__dict__.setdefault("_ifpc_ft_index", {})
    key = tuple(f.name for f in feet)
    idx = cache.get(key)
    if idx is None:
        idx = cache[key] = {
            "site": np.array([f.ft_site for f in feet], dtype=np.intp),
            "force": np.array([np.arange(f.force_adr, f.force_adr + 3) for f in feet], dtype=np.intp),
            "torque": np.array([np.arange(f.torque_adr, f.torque_adr + 3) for f in feet], dtype=np.intp),
            "body": np.array([f.ft_body for f in feet], dtype=np.intp),
            "w_grav": [(0.0, 0.0, float(f.subtree_mass * G0)) for f in feet],  # minus the weight: m g e_z
        }
        idx["force_torque"] = np.stack([idx["force"], idx["torque"]])[..., None]  # (2, nf, 3, 1)
    return idx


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


_LINANG = np.array([3, 4, 5, 0, 1, 2])  # MuJoCo (rot, lin) -> (lin, ang)
_OBJ_BODY = mujoco.mjtObj.mjOBJ_BODY
_EYE4 = np.eye(4)
_EYE4.flags.writeable = False


class _Views:
    """Views of the fixed-size arrays of one MjData that the measurement reads (an MjData's arrays do not move:
    the views stay those arrays; reading them through the MjData makes a new view each time)."""

    NAMES = ("qpos", "qvel", "xpos", "xmat", "site_xpos", "site_xmat", "subtree_com", "subtree_linvel",
             "subtree_angmom", "sensordata")
    __slots__ = ("data",) + NAMES

    def __init__(self, d):
        self.data = d
        for name in self.NAMES:
            setattr(self, name, getattr(d, name))


def views(world) -> _Views:
    """The :class:`_Views` of ``world.data``, kept on the world (made again for another MjData)."""
    v = world.__dict__.get("_ifpc_views")
    if v is None or v.data is not world.data:
        v = world.__dict__["_ifpc_views"] = _Views(world.data)
    return v


def state(world) -> State:
    """Measured state (needs ``mj_forward``/``mj_step`` to have run; subtree velocities are computed here)."""
    m, d = world.model, world.data
    a = views(world)
    theta = a.qpos[world.theta_qadr]   # fancy indexing: copies
    dtheta = a.qvel[world.theta_dadr]
    b = world.base_body
    T = _EYE4.copy()
    T[:3, :3] = a.xmat[b].reshape(3, 3)
    T[:3, 3] = a.xpos[b]
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, _OBJ_BODY, b, v, 0)
    mujoco.mj_subtreeVel(m, d)
    r = world.root_body
    com = a.subtree_com[r].copy()
    vcom = a.subtree_linvel[r].copy()
    mass = world.mass
    vx, vy, vz = vcom.tolist()
    lx, ly, lz = mass * vx, mass * vy, mass * vz               # m dr_G
    cx, cy, cz = com.tolist()
    hx, hy, hz = a.subtree_angmom[r].tolist()
    momentum = np.array([lx, ly, lz, (cy * lz - cz * ly) + hx, (cz * lx - cx * lz) + hy, (cx * ly - cy * lx) + hz])
    return State(theta, dtheta, T, v[_LINANG], com, vcom, momentum)
