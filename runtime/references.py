"""The references of a motion (paper section 2): inertial forces (eq. 2-5) and extremity trajectories.

A `Scenario` is a desired motion of a robot standing on its right foot RF: a CoM curve r_G(t),
the angular momentum about G L_G(t) (zero in the bundled scenarios), the free extremities'
trajectories and the contact phase. `Scenario.sample(t)` returns a `MotionRef` with every
reference the IFPC needs:

    Q_inertial_ref = dh_S/dt        = (m ddr_G ; r_G x m ddr_G + dL_G)            (eq. 3)
    iQ             = h_S            = (m dr_G  ; r_G x m dr_G  + L_G)             (eq. 4)
    iiQ                             = (m r_G   ; int_0^t (r_G x m dr_G + L_G))    (eq. 5)
    iiiQ           = int_0^t iiQ    (the third integral term of eq. 20's PID)
    Q_RF_ref       = Q_inertial_ref + g2, g2 = (m g0 e_z ; r_G x m g0 e_z)        (eq. 2, 15)

all in S (origin RF, z up, x forward), rows linear first (fx fy fz tx ty tz), or (x, z, pitch)
for a planar model. Integrals start at t = 0; they are computed by Gauss-Legendre quadrature
on a 10 ms grid (exact to rounding for these smooth curves), so d/dt iiQ == iQ to ~1e-12.

`controller_reference` turns a MotionRef into the controller's `Reference` of one tick (ifpc_ref_t).
Hand references are in B (the frame of `model.extremity`); the swing foot's is in S (the
ground-fixed frame; ^B xi = xi - xi_B, paper section 3.1, needs the measured base pose) -
`ExtremityRef.frame` says which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ifpc.conventions import G0, PLANAR_ROWS, Sole, as_six, zmp_from_wrench

from .controller import Reference
from .curves import Curve, ramp

# Gauss-Legendre nodes/weights on [0, 1] for the integral terms.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_GRID = 0.01  # s, quadrature grid of the integral terms


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays, or of two 3-vectors (np.cross is slow for small N)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


@dataclass(frozen=True)
class ExtremityRef:
    """Reference of one free extremity at one instant (eq. 16-17).

    frame: "B" (pose relative to the base, as `model.extremity` returns it) or "S" (absolute,
    in the support-foot frame: pose in B = inv(base_pose) @ pose in S, paper 3.1). pos, vel, acc (3,): the
    frame origin, m, m/s, m/s^2. rot (3, 3): orientation; omega, domega (3,): angular velocity
    and acceleration in the axes of `frame`. For a planar model take rows (x, z) of pos/vel/acc
    and the pitch atan2(rot[0, 2], rot[0, 0]) with omega[1], domega[1].
    """

    name: str
    frame: str
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    rot: np.ndarray
    omega: np.ndarray
    domega: np.ndarray

    @property
    def twist(self) -> np.ndarray:
        """(vel ; omega), 6, rows as the generated Jacobians."""
        return np.concatenate([self.vel, self.omega])

    @property
    def accel(self) -> np.ndarray:
        """(acc ; domega), 6."""
        return np.concatenate([self.acc, self.domega])


@dataclass(frozen=True)
class MotionRef:
    """Every reference at time t. Wrench-like arrays have nt rows (6, or 3 = (x, z, pitch) planar).

    phase: "single" (right foot only) or "double" (both feet; Q_RF is then the total ground
    wrench about RF). com, com_vel, com_acc, com_jerk (3,): r_G and its derivatives in S.
    L_G, dL_G (3,): angular momentum about G and its derivative. Q_inertial (eq. 3), iQ (eq. 4),
    iiQ (eq. 5), iiiQ (its integral, for eq. 20), g2 and Q_RF = Q_inertial + g2 (nt,).
    zmp (2,): desired ZMP (x, y) in S from eq. 6 applied to Q_RF (y = 0 in a planar model).
    extremities: ExtremityRef by extremity name. posture (nj,): the joint posture reference
    (the target of the joints in no chain and of the null space of redundant chains).
    """

    t: float
    phase: str
    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    com_jerk: np.ndarray
    L_G: np.ndarray
    dL_G: np.ndarray
    Q_inertial: np.ndarray
    iQ: np.ndarray
    iiQ: np.ndarray
    iiiQ: np.ndarray
    g2: np.ndarray
    Q_RF: np.ndarray
    zmp: np.ndarray
    extremities: dict[str, ExtremityRef]
    posture: np.ndarray


@dataclass(frozen=True)
class ExtremityPlan:
    """An extremity trajectory: frame ("B" or "S"), position curve, fixed orientation."""

    frame: str
    pos: Curve
    rot: np.ndarray


@dataclass
class Scenario:
    """A reference motion: curves, extremity plans, contact phases and the geometry to check it.

    phases: ((start time, "single" | "double"), ...) sorted, the first starting at 0.
    sole: the support (right) sole in S. second_sole: (pose of the left sole in S (4, 4), its
    rectangle in its own frame) for double support, else None.
    """

    name: str
    robot: str
    duration: float
    dt: float
    mass: float
    planar: bool
    com: Curve
    extremities: dict[str, ExtremityPlan]
    phases: tuple[tuple[float, str], ...]
    sole: Sole
    second_sole: tuple[np.ndarray, Sole] | None = None
    angular_momentum: Curve | None = None  # L_G(t); None: zero
    theta0: np.ndarray | None = None
    g0: float = G0
    description: str = ""
    steady: tuple[float, float] | None = None  # interval where the CoM oscillates at full amplitude
    # joint posture reference: theta0, blended (septic smoothstep) into posture_target over posture_blend (s)
    posture_target: np.ndarray | None = None
    posture_blend: tuple[float, float] = (0.0, 1.0)
    choices: tuple[str, ...] = ()  # what the planner chose for this robot and why (ifpc.runtime.planning)
    _nodes: np.ndarray = field(init=False, repr=False)
    _cum: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        # Cumulative integrals at grid nodes of (m r, iQ_ang, t iQ_ang), (K+1, 9).
        n = int(math.ceil((self.duration + 1.0) / _GRID))
        self._nodes = np.arange(n + 1) * _GRID
        a = self._nodes[:-1]
        ts = (a[:, None] + _GRID * _GL_X[None, :]).ravel()
        vals = self._integrands(ts).reshape(n, _GL_X.size, 9)
        steps = _GRID * np.einsum("k,nkc->nc", _GL_W, vals)
        self._cum = np.vstack([np.zeros((1, 9)), np.cumsum(steps, axis=0)])

    # -- pieces ------------------------------------------------------------------
    def com_derivs(self, t) -> np.ndarray:
        """r_G and its derivatives 0..3 at times t: (4, N, 3)."""
        return self.com.derivs(t)

    def angular_derivs(self, t) -> np.ndarray:
        """L_G and its derivatives 0..3 at times t: (4, N, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.angular_momentum is None:
            return np.zeros((4, t.size, 3))
        return self.angular_momentum.derivs(t)

    def _integrands(self, t, c=None, L=None) -> np.ndarray:
        """(m r_G, r_G x m dr_G + L_G, t (r_G x m dr_G + L_G)) at times t: (N, 9)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        c = self.com_derivs(t) if c is None else c
        L = self.angular_derivs(t) if L is None else L
        ang = _cross(c[0], self.mass * c[1]) + L[0]
        return np.hstack([self.mass * c[0], ang, t[:, None] * ang])

    def _quadrature_times(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(grid node index k, interval length h, Gauss points (N * 8,)) of int_{node k}^t."""
        if np.any(t < 0.0) or np.any(t > self._nodes[-1]):
            raise ValueError(f"{self.name}: t must lie in [0, {self._nodes[-1]:.2f}] s")
        k = np.minimum((t / _GRID).astype(int), self._nodes.size - 2)
        a = self._nodes[k]
        h = t - a
        return k, h, (a[:, None] + h[:, None] * _GL_X[None, :]).ravel()

    def wrenches(self, t) -> dict[str, np.ndarray]:
        """6D momentum terms at times t, each (N, 6): Q_inertial, iQ, iiQ, iiiQ, g2, Q_RF
        (plus "com" and "L", the (4, N, 3) derivative stacks of r_G and L_G)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        m = self.mass
        k, h, tq = self._quadrature_times(t)
        tt = np.concatenate([t, tq])          # one evaluation of the curves for both
        call, Lall = self.com_derivs(tt), self.angular_derivs(tt)
        c, L = call[:, :n], Lall[:, :n]
        vals = self._integrands(tq, call[:, n:], Lall[:, n:]).reshape(n, _GL_X.size, 9)
        I = self._cum[k] + h[:, None] * np.einsum("k,nkc->nc", _GL_W, vals)
        lin_int, ang_int, tang_int = I[:, 0:3], I[:, 3:6], I[:, 6:9]
        ez = np.array([0.0, 0.0, 1.0])
        Qi = np.hstack([m * c[2], _cross(c[0], m * c[2]) + L[1]])
        iQ = np.hstack([m * c[1], _cross(c[0], m * c[1]) + L[0]])
        iiQ = np.hstack([m * c[0], ang_int])
        # int_0^t int_0^s f = t F(t) - int_0^t s f(s) ds (Cauchy)
        iiiQ = np.hstack([lin_int, t[:, None] * ang_int - tang_int])
        g2 = np.hstack([np.broadcast_to(m * self.g0 * ez, c[0].shape), _cross(c[0], np.broadcast_to(m * self.g0 * ez, c[0].shape))])
        return {"Q_inertial": Qi, "iQ": iQ, "iiQ": iiQ, "iiiQ": iiiQ, "g2": g2, "Q_RF": Qi + g2,
                "com": c, "L": L}

    def rows(self, x: np.ndarray) -> np.ndarray:
        """The nt rows of 6D quantities (..., 6)."""
        return x[..., list(PLANAR_ROWS)] if self.planar else x

    def phase(self, t: float) -> str:
        cur = self.phases[0][1]
        for start, ph in self.phases:
            if t >= start:
                cur = ph
        return cur

    def times(self, dt: float | None = None) -> np.ndarray:
        """0, dt, ..., duration."""
        dt = self.dt if dt is None else dt
        return np.arange(int(round(self.duration / dt)) + 1) * dt

    def posture(self, t) -> np.ndarray:
        """The joint posture reference at times t, (N, nj): theta0, or theta0 blended into posture_target."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        theta0 = np.asarray(self.theta0, dtype=float)
        if self.posture_target is None:
            return np.broadcast_to(theta0, (t.size, theta0.size)).copy()
        b = ramp(t, *self.posture_blend)[0]
        return theta0 + b[:, None] * (np.asarray(self.posture_target, dtype=float) - theta0)

    def sample(self, t: float) -> MotionRef:
        """Every reference at time t (s, in [0, duration + 1])."""
        return self.sample_many([float(t)])[0]

    def sample_many(self, ts) -> list[MotionRef]:
        """sample(t) for every t of ts, computed in one vectorised pass (precompute a whole run)."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        w = self.wrenches(ts)
        c, L = w["com"], w["L"]
        zmp = zmp_from_wrench(w["Q_RF"])
        if self.planar:
            zmp[:, 1] = 0.0
        rows = {k: self.rows(w[k]) for k in ("Q_inertial", "iQ", "iiQ", "iiiQ", "g2", "Q_RF")}
        ext = {n: p.pos.derivs(ts) for n, p in self.extremities.items()}
        posture = self.posture(ts)
        zero = np.zeros(3)
        out = []
        for i, t in enumerate(ts.tolist()):
            exts = {n: ExtremityRef(n, self.extremities[n].frame, d[0, i], d[1, i], d[2, i],
                                    self.extremities[n].rot.copy(), zero.copy(), zero.copy()) for n, d in ext.items()}
            out.append(MotionRef(
                t=t, phase=self.phase(t),
                com=c[0, i], com_vel=c[1, i], com_acc=c[2, i], com_jerk=c[3, i], L_G=L[0, i], dL_G=L[1, i],
                Q_inertial=rows["Q_inertial"][i], iQ=rows["iQ"][i], iiQ=rows["iiQ"][i], iiiQ=rows["iiiQ"][i],
                g2=rows["g2"][i], Q_RF=rows["Q_RF"][i], zmp=zmp[i], extremities=exts, posture=posture[i],
            ))
        return out


# ----------------------------------------------------------------------------- controller references
def extremity_in_base(e: ExtremityRef, base_pose, base_twist=None, base_acc=None) -> ExtremityRef:
    """An extremity reference expressed relative to B, in B axes (frame "B" refs are returned as is).

    base_pose (4, 4): B in S; base_twist, base_acc (6,): (velocity of B's origin ; angular
    velocity) and their derivatives, in S axes (default 0: a base at rest). With r = p - o_B:
      p_B = R^T r,  v_B = R^T (dr - w x r),  a_B = R^T (ddr - dw x r - w x dr - w x (dr - w x r)),
      R_B = R^T R_S, w_B = R^T (w_S - w), dw_B = R^T (dw_S - dw - w x (w_S - w)),
    with dr = v - v_B0, ddr = a - a_B0: the time derivatives of the pose seen from B.
    """
    if e.frame == "B":
        return e
    T = np.asarray(base_pose, dtype=float)
    R, o = T[:3, :3], T[:3, 3]
    tw = np.zeros(6) if base_twist is None else np.asarray(base_twist, dtype=float)
    ac = np.zeros(6) if base_acc is None else np.asarray(base_acc, dtype=float)
    vo, w, ao, dw = tw[:3], tw[3:], ac[:3], ac[3:]
    r = e.pos - o
    dr = e.vel - vo
    u = dr - _cross(w, r)
    ddr = e.acc - ao
    wr = e.omega - w
    return ExtremityRef(
        e.name, "B", R.T @ r, R.T @ u,
        R.T @ (ddr - _cross(dw, r) - _cross(w, dr) - _cross(w, u)),
        R.T @ e.rot, R.T @ wr, R.T @ (e.domega - dw - _cross(w, wr)),
    )


def controller_reference(ref: MotionRef, model, theta=None, dtheta=None, *, base_pose=None, base_twist=None,
                         base_acc=None, posture=None):
    """The `ifpc.runtime.controller.Reference` of one tick from a MotionRef.

    Q = ref.Q_inertial, iQ = ref.iQ, iiQ = ref.iiQ (integrals from t = 0: reset the controller
    at t = 0); ext_pose / ext_vel / ext_acc in model.extremity_names order, in B, with nt rows
    (vel ; omega) / (acc ; domega) (planar: x, z, pitch); posture = `posture` if given, else ref.posture.
    Frame-"S" references (the swing foot) are expressed in B (paper section 3.1, ^B xi = xi - xi_B)
    with the base pose, twist and acceleration: the measured ones if given (base_pose 4x4;
    base_twist, base_acc = (velocity of B's origin ; angular velocity) and its derivative in S
    axes, nt or 6 rows: on a robot the IMU and kinematics, the acceleration e.g. the measured
    twist differenced over one tick), else the kinematic pose and twist from theta, dtheta
    (model.base_pose). Without base_acc the reference in B ignores the base's acceleration and the
    extremity PD absorbs it, lagging by about |a_B| / kP_p (a few mm for the support leg's
    compensating motions). Extremities without a reference hold nothing: they are required.
    """
    nt, planar = model.nt, model.planar
    missing = [n for n in model.extremity_names if n not in ref.extremities]
    if missing:
        raise KeyError(f"motion reference has no extremity '{missing[0]}' (has: {', '.join(ref.extremities)})")
    needs_base = any(ref.extremities[n].frame != "B" for n in model.extremity_names)
    if needs_base and (base_pose is None or base_twist is None):
        if theta is None:
            raise ValueError("an extremity reference is in S: give base_pose and base_twist, or theta and dtheta")
        T, J = model.base_pose(theta)
        base_pose = T if base_pose is None else base_pose
        if base_twist is None:
            base_twist = J @ np.asarray(dtheta if dtheta is not None else np.zeros(model.nj), dtype=float)
    bt, ba = _six(base_twist, planar), _six(base_acc, planar)
    rows = list(PLANAR_ROWS) if planar else list(range(6))
    ne = len(model.extremity_names)
    pose = np.zeros((ne, 4, 4))
    vel = np.zeros((ne, nt))
    acc = np.zeros((ne, nt))
    for i, n in enumerate(model.extremity_names):
        e = extremity_in_base(ref.extremities[n], base_pose, bt, ba) if needs_base else ref.extremities[n]
        pose[i, :3, :3], pose[i, :3, 3], pose[i, 3, 3] = e.rot, e.pos, 1.0
        vel[i] = e.twist[rows]
        acc[i] = e.accel[rows]
    if posture is None:
        posture = ref.posture
    return Reference(Q=np.array(ref.Q_inertial), iQ=np.array(ref.iQ), iiQ=np.array(ref.iiQ), ext_pose=pose,
                     ext_vel=vel, ext_acc=acc, posture=np.asarray(posture, dtype=float).copy(), phase=ref.phase)


def _six(x, planar: bool) -> np.ndarray | None:
    """A twist given with nt rows (planar: x, z, pitch) as 6 rows."""
    return None if x is None else as_six(x) if planar else np.asarray(x, dtype=float)


# ----------------------------------------------------------------------------- a whole run's references, packed
def fill_reference_table(table, refs, model) -> list[int]:
    """Write into ``table`` (``Controller.reference_table(len(refs))``) what ``controller_reference(refs[k], model,
    ...)`` gives of row k that depends on time only: Q, iQ, iiQ, posture (``ref.posture``), phase and the pose,
    twist and acceleration rows of the extremities referenced in B. Returns the indices (model.extremity_names
    order) of the extremities referenced in S, whose rows need the measured base at each tick
    (:func:`extremity_rows_in_base`, into ``table.fields``). ValueError unless every ref has the same frames."""
    from .controller import _phase

    names = list(model.extremity_names)
    for ref in refs:
        missing = [n for n in names if n not in ref.extremities]
        if missing:
            raise KeyError(f"motion reference has no extremity '{missing[0]}' (has: {', '.join(ref.extremities)})")
    frames = [refs[0].extremities[n].frame for n in names] if refs else []
    if any([r.extremities[n].frame for n in names] != frames for r in refs):
        raise ValueError("the extremities' reference frames change during the run")
    f = table.fields
    if not refs:
        return []
    f["Q"][...] = np.array([r.Q_inertial for r in refs])
    f["iQ"][...] = np.array([r.iQ for r in refs])
    f["iiQ"][...] = np.array([r.iiQ for r in refs])
    f["posture"][...] = np.array([r.posture for r in refs])
    f["phase"][...] = [_phase(r.phase) for r in refs]
    rows = list(PLANAR_ROWS) if model.planar else list(range(6))
    in_s = [i for i, fr in enumerate(frames) if fr != "B"]
    # controller_reference moves every extremity through extremity_in_base when one is in S: one in B comes back as is
    for i, n in enumerate(names):
        if i in in_s:
            continue
        es = [r.extremities[n] for r in refs]
        pose = np.zeros((len(es), 4, 4))
        pose[:, :3, :3] = np.array([e.rot for e in es])
        pose[:, :3, 3] = np.array([e.pos for e in es])
        pose[:, 3, 3] = 1.0
        f["ext_pose"][:, i] = pose
        f["ext_vel"][:, i] = np.array([np.concatenate([e.vel, e.omega]) for e in es])[:, rows]
        f["ext_acc"][:, i] = np.array([np.concatenate([e.acc, e.domega]) for e in es])[:, rows]
    return in_s


def extremity_rows_in_base(e: ExtremityRef, base_pose, base_twist, base_acc, planar: bool):
    """(pose (4, 4), twist (nt,), acceleration (nt,)) of ``e`` in B as controller_reference writes them for an
    extremity referenced in S, with the measured base (``base_twist``, ``base_acc``: 6 rows or nt rows planar, or
    None: at rest): :func:`extremity_in_base`'s arithmetic, its five rotations by R^T in one stacked product."""
    T = np.asarray(base_pose, dtype=float)
    R = T[:3, :3]
    ox, oy, oz = T[:3, 3].tolist()
    tw = (0.0,) * 6 if base_twist is None else _six(base_twist, planar).tolist()
    ac = (0.0,) * 6 if base_acc is None else _six(base_acc, planar).tolist()
    vox, voy, voz, wx, wy, wz = tw
    aox, aoy, aoz, dwx, dwy, dwz = ac
    px, py, pz = e.pos.tolist()
    vx, vy, vz = e.vel.tolist()
    ax, ay, az = e.acc.tolist()
    ex, ey, ez = e.omega.tolist()
    dex, dey, dez = e.domega.tolist()
    rx, ry, rz = px - ox, py - oy, pz - oz                         # r = p - o_B
    drx, dry, drz = vx - vox, vy - voy, vz - voz                   # dr = v - v_B0
    ux = drx - (wy * rz - wz * ry)                                 # u = dr - w x r
    uy = dry - (wz * rx - wx * rz)
    uz = drz - (wx * ry - wy * rx)
    ddx, ddy, ddz = ax - aox, ay - aoy, az - aoz                   # ddr = a - a_B0
    qx, qy, qz = ex - wx, ey - wy, ez - wz                         # wr = w_S - w
    # ddr - dw x r - w x dr - w x u
    acx = ddx - (dwy * rz - dwz * ry) - (wy * drz - wz * dry) - (wy * uz - wz * uy)
    acy = ddy - (dwz * rx - dwx * rz) - (wz * drx - wx * drz) - (wz * ux - wx * uz)
    acz = ddz - (dwx * ry - dwy * rx) - (wx * dry - wy * drx) - (wx * uy - wy * ux)
    # dw_S - dw - w x wr
    dqx = dex - dwx - (wy * qz - wz * qy)
    dqy = dey - dwy - (wz * qx - wx * qz)
    dqz = dez - dwz - (wx * qy - wy * qx)
    RT = R.T
    p, v, a, w, dw = np.matmul(RT, np.array([[rx, ry, rz], [ux, uy, uz], [acx, acy, acz], [qx, qy, qz],
                                             [dqx, dqy, dqz]])[:, :, None]).reshape(5, 3)
    pose = np.zeros((4, 4))
    pose[:3, :3] = RT @ e.rot
    pose[:3, 3] = p
    pose[3, 3] = 1.0
    if planar:
        rows = list(PLANAR_ROWS)
        return pose, np.concatenate([v, w])[rows], np.concatenate([a, dw])[rows]
    return pose, np.concatenate([v, w]), np.concatenate([a, dw])
