"""Motion generation (paper section 2): the reference inertial forces and extremity trajectories.

A `Scenario` is a desired motion of a robot standing on its right foot RF: a CoM curve r_G(t),
the angular momentum about G L_G(t) (zero here), the free extremities' trajectories and the
contact phase. `Scenario.sample(t)` returns a `MotionRef` with every reference the IFPC needs:

    Q_inertial_ref = dh_S/dt        = (m ddr_G ; r_G x m ddr_G + dL_G)            (eq. 3)
    iQ             = h_S            = (m dr_G  ; r_G x m dr_G  + L_G)             (eq. 4)
    iiQ                             = (m r_G   ; int_0^t (r_G x m dr_G + L_G))    (eq. 5)
    iiiQ           = int_0^t iiQ    (the third integral term of eq. 20's PID)
    Q_RF_ref       = Q_inertial_ref + g2, g2 = (m g0 e_z ; r_G x m g0 e_z)        (eq. 2, 15)

all in S (origin RF, z up, x forward), rows linear first (fx fy fz tx ty tz), or (x, z, pitch)
for a planar model. Integrals start at t = 0; they are computed by Gauss-Legendre quadrature
on a 10 ms grid (exact to rounding for these smooth curves), so d/dt iiQ == iQ to ~1e-12.

Every curve is built from septic smoothstep blends s(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7
(s(0) = 0, s(1) = 1, and s', s'', s''' vanish at both ends), so all references are C3:
position, velocity, acceleration and jerk are continuous, at rest where a blend starts.

    sc = scenario("paper")                 # or scenario("paper", model, config, theta0)
    ref = sc.sample(2.5)
    ref.Q_RF, ref.zmp, ref.extremities["hand"].pos

Scenarios (`SCENARIOS`):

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

Hand references are in B (the frame of `model.extremity`); the swing foot's is in S (the
ground-fixed frame; ^B xi = xi - xi_B, paper section 3.1, needs the measured base pose) -
`ExtremityRef.frame` says which.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

G0 = 9.81
PLANAR_ROWS = (0, 2, 4)  # (x, z, pitch) of the 6D rows, as in ifpc.derive.specs
REPO = Path(__file__).resolve().parents[1]

# Gauss-Legendre nodes/weights on [0, 1] for the integral terms.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_GRID = 0.01  # s, quadrature grid of the integral terms


class UnknownScenario(ValueError):
    """A scenario name that is not in SCENARIOS; the message lists the valid ones."""


# ----------------------------------------------------------------------------- curves
# A curve maps times t (N,) to its derivative stack (4, N, 3): value, 1st, 2nd, 3rd derivative.

def smoothstep(u) -> np.ndarray:
    """Septic smoothstep and its u-derivatives 0..3, (4, N); 0 for u <= 0, 1 for u >= 1 (C3)."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    w = u * (1.0 - u)
    return np.stack([
        u**4 * (35.0 - 84.0 * u + 70.0 * u**2 - 20.0 * u**3),
        140.0 * w**3,
        420.0 * w**2 * (1.0 - 2.0 * u),
        840.0 * w * (1.0 - 5.0 * u + 5.0 * u**2),
    ])


def ramp(t, t0: float, t1: float) -> np.ndarray:
    """0 before t0, 1 after t1, septic smoothstep between: time derivatives 0..3, (4, N)."""
    T = t1 - t0
    s = smoothstep((np.asarray(t, dtype=float) - t0) / T)
    return s / np.array([1.0, T, T**2, T**3])[:, None]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (np.cross is slow for small N)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _leibniz(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Derivative stack 0..3 of a product, from the stacks of its factors (broadcasting)."""
    return np.stack([
        a[0] * b[0],
        a[1] * b[0] + a[0] * b[1],
        a[2] * b[0] + 2 * a[1] * b[1] + a[0] * b[2],
        a[3] * b[0] + 3 * a[2] * b[1] + 3 * a[1] * b[2] + a[0] * b[3],
    ])


class Curve:
    """A C3 curve in R^3; `derivs(t)` -> (4, N, 3)."""

    def derivs(self, t) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def __add__(self, other: "Curve") -> "Curve":
        return Sum((self, other))


@dataclass(frozen=True)
class Constant(Curve):
    """A fixed point p."""

    p: tuple[float, float, float]

    def derivs(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((4, t.size, 3))
        out[0] = np.asarray(self.p, dtype=float)
        return out


@dataclass(frozen=True)
class Blend(Curve):
    """delta * ramp(t, t0, t1): a rest-to-rest move by delta over [t0, t1]."""

    delta: tuple[float, float, float]
    t0: float
    t1: float

    def derivs(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return ramp(t, self.t0, self.t1)[:, :, None] * np.asarray(self.delta, dtype=float)


@dataclass(frozen=True)
class Ellipse(Curve):
    """env(t) (u sin(w (t - t0)) + v (cos(w (t - t0)) - shift)), w = 2 pi / period, shift = 1 if
    `through_start` (the curve passes through 0 at the phase origin: the ellipse's v-extreme is the
    start point) else 0 (the ellipse is centred on 0).

    env rises 0 -> 1 over [t0, t0 + ramp_in] and falls 1 -> 0 over [t_stop - ramp_out, t_stop]
    (t_stop = inf: never). With env(t0) = env'(t0) = env''(t0) = 0 the curve starts at rest at 0.
    """

    u: tuple[float, float, float]
    v: tuple[float, float, float]
    period: float
    t0: float
    ramp_in: float
    t_stop: float = math.inf
    ramp_out: float = 0.0
    through_start: bool = False

    def envelope(self, t) -> np.ndarray:
        env = ramp(t, self.t0, self.t0 + self.ramp_in)
        if math.isfinite(self.t_stop):
            down = -ramp(t, self.t_stop - self.ramp_out, self.t_stop)
            down[0] += 1.0
            env = _leibniz(env, down)
        return env

    def derivs(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2.0 * math.pi / self.period
        ph = w * (t - self.t0)
        s, c = np.sin(ph), np.cos(ph)
        # d^k/dt^k of sin: w^k (s, c, -s, -c)[k]; of cos: w^k (c, -s, -c, s)[k]
        ds = np.stack([s, w * c, -w**2 * s, -w**3 * c])
        dc = np.stack([c - 1.0 if self.through_start else c, -w * s, -w**2 * c, w**3 * s])
        wave = ds[:, :, None] * np.asarray(self.u, float) + dc[:, :, None] * np.asarray(self.v, float)
        return _leibniz(self.envelope(t)[:, :, None], wave)


@dataclass(frozen=True)
class Sum(Curve):
    parts: tuple[Curve, ...]

    def derivs(self, t) -> np.ndarray:
        return sum(p.derivs(t) for p in self.parts)


@dataclass(frozen=True)
class FunctionCurve(Curve):
    """A curve from a function t (N,) -> (4, N, 3): for hand-built references (tests, experiments)."""

    fn: Callable[[np.ndarray], np.ndarray]

    def derivs(self, t) -> np.ndarray:
        return np.asarray(self.fn(np.atleast_1d(np.asarray(t, dtype=float))), dtype=float)


# ----------------------------------------------------------------------------- references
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


@dataclass(frozen=True)
class Rect:
    """A sole rectangle in its own frame (x_back < 0 < x_front, y_right < 0 < y_left), m."""

    x_front: float
    x_back: float
    y_left: float
    y_right: float

    def corners(self) -> np.ndarray:
        """(4, 2) counter-clockwise corners (x, y)."""
        return np.array([[self.x_back, self.y_right], [self.x_front, self.y_right],
                         [self.x_front, self.y_left], [self.x_back, self.y_left]])


def zmp_from_wrench(Q6: np.ndarray) -> np.ndarray:
    """ZMP (x, y) on the ground z = 0 from ground wrenches about RF (..., 6) by eq. 6:
    tau_x = y f_z, tau_y = -x f_z. NaN where f_z = 0."""
    Q6 = np.asarray(Q6, dtype=float)
    fz = Q6[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([-Q6[..., 4] / fz, Q6[..., 3] / fz], axis=-1)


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
    nt: int
    planar: bool
    com: Curve
    extremities: dict[str, ExtremityPlan]
    phases: tuple[tuple[float, str], ...]
    sole: Rect
    second_sole: tuple[np.ndarray, Rect] | None = None
    angular_momentum: Curve | None = None  # L_G(t); None: zero
    theta0: np.ndarray | None = None
    g0: float = G0
    description: str = ""
    steady: tuple[float, float] | None = None  # interval where the CoM oscillates at full amplitude
    # joint posture reference: theta0, blended (septic smoothstep) into posture_target over posture_blend (s)
    posture_target: np.ndarray | None = None
    posture_blend: tuple[float, float] = (0.0, 1.0)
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

    def extremity_ref(self, name: str, t: float) -> ExtremityRef:
        plan = self.extremities[name]
        p = plan.pos.derivs(t)[:, 0]
        z = np.zeros(3)
        return ExtremityRef(name, plan.frame, p[0], p[1], p[2], plan.rot.copy(), z, z.copy())

    def sample(self, t: float) -> MotionRef:
        """Every reference at time t (s, in [0, duration + 1])."""
        return self.sample_many([float(t)])[0]

    def reference(self, t: float, model, theta=None, dtheta=None, **base):
        """The controller's Reference at time t (see `controller_reference`)."""
        return controller_reference(self.sample(t), model, theta, dtheta, **base)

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


# ----------------------------------------------------------------------------- factory
def _robot_data(model, config, theta0):
    """(sole Rect, posture dict) from a RobotConfig, a parsed TOML mapping, or the model's manifest."""
    if config is None:
        config = tomllib.loads(model.manifest["config"]["text"])
    if isinstance(config, Mapping):
        sole = config.get("sole")
        posture = dict(config.get("posture", {}))
    else:
        sole = config.sole
        posture = dict(config.posture)
        if sole is not None:
            sole = {k: getattr(sole, k) for k in ("x_front", "x_back", "y_left", "y_right")}
    if sole is None:
        raise ValueError(f"{model.name}: the robot config has no [sole] table (needed for the support polygon)")
    rect = Rect(*(float(sole[k]) for k in ("x_front", "x_back", "y_left", "y_right")))
    if theta0 is None:
        theta0 = np.array([float(posture.get(n, 0.0)) for n in model.joint_names])
    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (model.nj,):
        raise ValueError(f"theta0: expected shape ({model.nj},), got {theta0.shape}")
    return rect, theta0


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
    return Scenario(name=name, robot=model.name, duration=duration, dt=dt, mass=float(model.mass), nt=model.nt,
                    planar=model.planar, com=com, extremities=extremities, phases=phases, sole=sole,
                    second_sole=second, theta0=theta0, g0=float(model.manifest["robot"].get("g0", G0)),
                    description=description, steady=steady, posture_target=posture_target,
                    posture_blend=posture_blend)


def so3_log(R: np.ndarray) -> np.ndarray:
    """w with R = exp([w]x), for rotations away from pi."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    a = math.acos(c)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w if a < 1e-9 else w * (a / math.sin(a))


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
    from .feasibility import joint_limits

    lo, hi = (x[joints] for x in joint_limits(model))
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
    mirrored = Rect(sole.x_front, sole.x_back, -sole.y_right, -sole.y_left)
    return _common(model, "talos-one-foot", 18.0, 0.005, com, plans, ((0.0, "double"), (2.0, "single")), sole,
                   theta0, second=(lf, mirrored), posture_target=ready, posture_blend=(0.0, 1.9),
                   description="Talos: CoM over the right foot (0-2 s, double support; the arms to a planned null-space "
                               "posture), left foot up 5 cm (2-3 s), "
                               f"CoM ellipse x 1.25 cm, z 2.5 cm ({_where(centred)}) from 3 s to rest by 12 s, hand circles "
                               f"(5 cm, {'centred on' if centred else 'lowest point at'} the start) from 4 s",
                   steady=(5.0, 10.0))


# name -> (builder, generated folder name)
SCENARIOS: dict[str, tuple[Callable[..., Scenario], str]] = {
    "paper": (paper, "hrp2_sagittal"),
    "talos-one-foot": (talos_one_foot, "talos_rf"),
}


def scenario_names() -> list[str]:
    return list(SCENARIOS)


def generated_folder(name: str) -> Path:
    """The committed generated folder a scenario runs on."""
    return REPO / "generated" / SCENARIOS[name][1]


def scenario(name: str, model=None, config=None, theta0=None, *, scale: float = 1.0, centred: bool = False) -> Scenario:
    """Build a scenario by name. model: `ifpc.runtime.load(...)` of its generated folder (default: the
    committed one); config: a RobotConfig or parsed robot.toml (default: the manifest's copy);
    theta0: initial joint angles (default: the config's [posture]); scale: CoM oscillation amplitude factor;
    centred: CoM ellipse centred on its starting point instead of topped by it (see the module docstring)."""
    if name not in SCENARIOS:
        raise UnknownScenario(f"unknown scenario '{name}' (valid: {', '.join(SCENARIOS)})")
    builder, folder = SCENARIOS[name]
    if model is None:
        from .load import load
        model = load(REPO / "generated" / folder)
    return builder(model, config, theta0, scale=scale, centred=centred)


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
    u = dr - np.cross(w, r)
    ddr = e.acc - ao
    wr = e.omega - w
    return ExtremityRef(
        e.name, "B", R.T @ r, R.T @ u,
        R.T @ (ddr - np.cross(dw, r) - np.cross(w, dr) - np.cross(w, u)),
        R.T @ e.rot, R.T @ wr, R.T @ (e.domega - dw - np.cross(w, wr)),
    )


def _six(x, planar: bool) -> np.ndarray | None:
    """A twist given with nt rows (planar: x, z, pitch) as 6 rows."""
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    if planar and x.shape == (3,):
        out = np.zeros(6)
        out[list(PLANAR_ROWS)] = x
        return out
    return x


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
    from .controller import Reference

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
