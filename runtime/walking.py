"""A walking pattern: footsteps, the desired ZMP, the CoM from ZMP preview control and the swing feet.

Kajita et al. 2003, "Biped walking pattern generation by using preview control of zero-moment point"
(ICRA 2003): the CoM r_G = (x, y, z_c) of a cart on a table of height z_c has the ZMP

    p = x - (z_c / g) x''                                        (cart-table model)

and with the jerk u = x''' as input it is the linear system (x, x', x'')' = A (x, x', x'') + B u. Its
discretisation at dt (x_{k+1} = A x_k + B u_k, p_k = C x_k) is driven by an LQ servo with an integrator
that previews the desired ZMP over a horizon (1.6 s): the CoM whose cart-table ZMP tracks the desired ZMP.

Frames and units. W, the world frame, is the support sole frame S at t = 0: origin RF (the right sole
frame's origin), z up, x forward, metres, seconds, radians. The robot starts at rest in double support,
the right foot at (0, 0), the left foot at (0, step_width); the soles are flat (z = 0) and their
orientation stays that of W (a straight walk). The RIGHT foot supports first: the LEFT foot swings
first (the bundled robots stand on their right foot, `support = "right"`).

    plan = walk(steps=10, step_length=0.15, step_time=0.8, double_time=0.2, step_width=0.2,
                com_height=0.8, sole=Sole(0.1, -0.1, 0.05, -0.05))
    plan.com.derivs(t)       # (4, N, 3): r_G and its 3 derivatives in W (C3: eqs. 3-5 are smooth)
    plan.zmp(t)              # (N, 2): the desired ZMP (x, y) in W
    plan.support_pose(t)     # (4, 4): the current support sole frame (origin RF) in W
    plan.feet["left"].derivs(t)   # (4, N, 3): the left sole frame's origin in W

* Footprints (`footprints`, (foot, x, y) of the sole frame origins in W): [0] and [1] are the initial
  stance (the first swing foot, the left; then the first support foot, the right); footprint [k + 1]
  is where step k = 1..steps lands: x = min(k, steps - 1) L, y = step_width (left) or 0 (right). Every
  step but the last lands L ahead of the previous footprint; the last one lands beside the other foot,
  so the walk ends with the feet side by side at x = (steps - 1) L. Single support k stands on
  footprint [k] and swings the other foot from footprint [k - 1] to footprint [k + 1].
* Phases (`phases`, (t_start, "double" | "right" | "left"), "right" = standing on the right foot only):
  double for `rest`, then steps x (single for step_time, double for double_time), the last double
  lasting `rest` instead. `duration` = 2 rest + steps step_time + (steps - 1) double_time.
* The desired ZMP (m, in W): at the start point (`com0`, default the middle of the two sole centres)
  until double_time before the first lift-off, then at the centre of the support sole in every single
  support, moving from one sole centre to the next along a septic smoothstep over each double support,
  and over the first double_time of the final rest to the middle of the final soles, where it stays.
* The CoM (m, in W): (x, y) from the preview servo started at rest over `com0`, z = com_height; a
  `Sampled` curve of the stack (x, x', x'', u) on the dt grid, held at rest after `duration`.
* The swing foot of single support k (`steps[k - 1]`, and `feet[foot]`: the foot over the whole walk):
  x = x_a + (x_b - x_a) s(u), s the septic smoothstep of curves.py, z = lift 256 u^4 (1 - u)^4,
  u = (t - t_0) / step_time: at its footprints with zero velocity, acceleration and jerk at lift-off
  and landing, at `lift` (m) at mid-step, never below the ground; orientation that of W.
* The support point (`support`, `support_pose`): in single support the standing foot; in double
  support the foot that supports in the next single support, i.e. the foot that landed last (the
  right foot in the initial double support, the last step's foot in the final one). About the current
  support point, r_G - RF with RF = support_pose(t)[:3, 3]: RF is piecewise constant, so the
  derivatives of eqs. 3-4 are those of r_G, while the integrals of eq. 5 jump at each switch.
* Rest: with rest - double_time >= the horizon (the default rest = 2 s) the servo sees no ZMP change at
  t = 0, so the CoM starts exactly at rest (jerk included); at `duration` it is settled to ~1e-4 m/s
  and ~1e-3 m/s^2, then held (the Sampled curve's derivatives are 0 beyond its grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ifpc.conventions import G0, Sole

from .curves import Blend, Constant, Curve, Sampled, Sum, smoothstep

#: Kajita 2003's weights: Q_e on the ZMP error, Q_x = 0 on the state increments, R on the jerk increments
Q_ERROR = 1.0
R_JERK = 1e-6

#: the preview horizon of the desired ZMP, s (Kajita 2003: 1.6 s)
HORIZON = 1.6


# ----------------------------------------------------------------------------- preview control
def cart_table(dt: float, z_c: float, g: float = G0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (3, 3), B (3,), C (3,)) of the cart-table model discretised at dt, state (x, x', x'')."""
    # x_{k+1} = A x_k + B u_k with u = x''' held over dt; p_k = C x_k = x_k - (z_c / g) x''_k
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    C = np.array([1.0, 0.0, -z_c / g])
    return A, B, C


def servo_model(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A~ (4, 4), B~ (4,)) of the servo's augmented state X_k = (e_k ; x_k - x_{k-1}), e_k = p_k - p_ref_k."""
    # e_{k+1} = e_k + C A dx_k + C B du_k - dp_ref_{k+1},  dx_{k+1} = A dx_k + B du_k
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    return At, np.concatenate([[C @ B], B])


def riccati(A: np.ndarray, B: np.ndarray, Q: np.ndarray, r: float, tol: float = 1e-14,
            max_iter: int = 100_000) -> np.ndarray:
    """The stabilising solution P of the discrete algebraic Riccati equation of (A, B, Q, r), single input,
    by value iteration from P = Q."""
    # P = Q + A'PA - A'PB (r + B'PB)^-1 B'PA
    P = Q.copy()
    for _ in range(max_iter):
        PB = P @ B
        nxt = Q + A.T @ P @ A - np.outer(A.T @ PB, PB @ A) / (r + B @ PB)
        if np.max(np.abs(nxt - P)) <= tol * np.max(np.abs(nxt)):
            return nxt
        P = nxt
    raise RuntimeError(f"the Riccati iteration did not converge in {max_iter} iterations")


@dataclass(frozen=True, eq=False)
class PreviewGains:
    """The preview servo of the cart-table model: Riccati solution P (4, 4), state gain K = (K_e, K_x) (4,)
    and preview gains f (n_preview,) for the desired-ZMP increments 1..n_preview ticks ahead."""

    dt: float
    z_c: float
    g: float
    P: np.ndarray
    K: np.ndarray
    f: np.ndarray

    @property
    def horizon(self) -> float:
        """The preview horizon, s."""
        return self.f.size * self.dt


def preview_gains(dt: float, z_c: float, g: float = G0, horizon: float = HORIZON, q_e: float = Q_ERROR,
                  r: float = R_JERK) -> PreviewGains:
    """The LQ preview servo minimising sum q_e e_k^2 + r du_k^2 (Kajita 2003, Q_x = 0) at dt for CoM height z_c."""
    At, Bt = servo_model(*cart_table(dt, z_c, g))
    Q = np.zeros((4, 4))
    Q[0, 0] = q_e
    P = riccati(At, Bt, Q, r)
    s = r + Bt @ P @ Bt
    K = Bt @ P @ At / s                                   # du_k = -K X_k: the LQ state feedback
    Ac = At - np.outer(Bt, K)
    # f_j = -(r + B'PB)^-1 B' (Ac')^(j-1) P I, I = (1, 0, 0, 0): the optimal response to the known
    # future disturbance -I dp_ref_{k+j} (Katayama et al. 1985; Kajita 2003's G_p(j), G_p(1) = -G_i)
    n = int(round(horizon / dt))
    f = np.zeros(n)
    X = P[:, 0].copy()
    for j in range(n):
        f[j] = -(Bt @ X) / s
        X = Ac.T @ X
    return PreviewGains(dt=dt, z_c=z_c, g=g, P=P, K=K, f=f)


def preview_track(gains: PreviewGains, p_ref: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cart states x_k (3, K, D) and jerks u_k (K, D) of the servo from rest at x0 (D,) tracking p_ref
    (K + n_preview, D) (K ticks and the preview beyond them), every column an independent axis."""
    A, B, C = cart_table(gains.dt, gains.z_c, gains.g)
    Ke, Kx = gains.K[0], gains.K[1:]
    n, K = gains.f.size, p_ref.shape[0] - gains.f.size
    dp = np.diff(p_ref, axis=0)                          # dp[i] = p_ref_{i+1} - p_ref_i
    # the preview term sum_{j=1}^{n} f_j dp_ref_{k+j} of every k at once (n = 0: no preview, 0)
    ahead = np.einsum("kdj,j->kd", np.lib.stride_tricks.sliding_window_view(dp, n, axis=0)[:K], gains.f)
    x = np.zeros((3, p_ref.shape[1]))
    x[0] = x0
    dx = np.zeros_like(x)
    u = np.zeros(p_ref.shape[1])
    xs, us = np.zeros((3, K, p_ref.shape[1])), np.zeros((K, p_ref.shape[1]))
    for k in range(K):
        e = C @ x - p_ref[k]
        # du_k = -K_e e_k - K_x (x_k - x_{k-1}) - sum_j f_j dp_ref_{k+j}, u_k = u_{k-1} + du_k (u_{-1} = 0,
        # x_{-1} = x_0): summed, Kajita's u_k = -G_i sum_{i<=k} e_i - G_x x_k - sum_j G_p(j) p_ref_{k+j}
        # with G_i = K_e, G_x = K_x, G_p(j) = f_j, plus the constant K_x x_0 + sum_j f_j p_ref_{j-1}
        u = u - Ke * e - Kx @ dx - ahead[k]
        xs[:, k], us[k] = x, u
        nxt = A @ x + np.outer(B, u)
        dx, x = nxt - x, nxt
    return xs, us


# ----------------------------------------------------------------------------- the pattern
@dataclass(frozen=True)
class Lift(Curve):
    """height * 256 w^4, w = u (1 - u), u = (t - t0) / (t1 - t0): 0 outside [t0, t1], height at mid-interval,
    value and 3 derivatives zero at both ends (C3), never negative for height >= 0."""

    height: tuple[float, float, float]
    t0: float
    t1: float

    def derivs(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        T = self.t1 - self.t0
        u = np.clip((t - self.t0) / T, 0.0, 1.0)
        w, dw = u * (1.0 - u), 1.0 - 2.0 * u             # w' = 1 - 2u, w'' = -2, w''' = 0
        b = np.stack([256.0 * w**4,
                      1024.0 * w**3 * dw,
                      1024.0 * (3.0 * w**2 * dw**2 - 2.0 * w**3),
                      1024.0 * (6.0 * w * dw**3 - 18.0 * w**2 * dw)])
        b /= np.array([1.0, T, T**2, T**3])[:, None]     # d/dt = (1/T) d/du
        return b[:, :, None] * np.asarray(self.height, dtype=float)


@dataclass(frozen=True)
class Step:
    """One single support: `foot` swings from `start` to `end` ((x, y) of its sole frame origin in W) over
    [t0, t1] while `support` stands; `curve` is the swing sole origin in W (at `start` before t0, `end` after)."""

    foot: str
    support: str
    t0: float
    t1: float
    start: tuple[float, float]
    end: tuple[float, float]
    curve: Curve


@dataclass(frozen=True, eq=False)
class Walk:
    """A planned walk in W (module docstring): CoM curve, desired ZMP knots, footprints, steps and phases."""

    com: Curve
    footprints: tuple[tuple[str, float, float], ...]
    steps: tuple[Step, ...]
    phases: tuple[tuple[float, str], ...]
    feet: dict[str, Curve]
    duration: float
    gains: PreviewGains
    zmp_knots: tuple[np.ndarray, np.ndarray]  # (times (M,), ZMP (M, 2)): smoothstep between consecutive knots

    def zmp(self, t) -> np.ndarray:
        """The desired ZMP (x, y) in W at times t, (N, 2)."""
        return _knot_curve(*self.zmp_knots, t)

    def phase(self, t: float) -> str:
        """The phase at time t: "double", "right" or "left" (the foot standing alone)."""
        return [ph for start, ph in self.phases if start <= max(t, 0.0)][-1]

    def _landed(self, t: float) -> int:
        """The number of steps landed by time t."""
        return sum(1 for s in self.steps if t >= s.t1)

    def support(self, t: float) -> str:
        """The support foot at time t: the standing foot, in double support the one that landed last."""
        return self.footprints[self._landed(t) + 1][0]

    def support_pose(self, t: float) -> np.ndarray:
        """The pose (4, 4) in W of the current support sole frame (origin RF) at time t."""
        _, x, y = self.footprints[self._landed(t) + 1]
        T = np.eye(4)
        T[:2, 3] = x, y
        return T

    def swing(self, t: float) -> tuple[str, np.ndarray] | None:
        """(foot, derivative stack (4, 3) of its sole origin in W) of the foot swinging at t; None in double support."""
        for s in self.steps:
            if s.t0 <= t < s.t1:
                return s.foot, s.curve.derivs(t)[:, 0]
        return None


def _knot_curve(times: np.ndarray, values: np.ndarray, t) -> np.ndarray:
    """values[i] + (values[i + 1] - values[i]) s((t - times[i]) / (times[i + 1] - times[i])) on each knot interval."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    u = (t - times[i]) / (times[i + 1] - times[i])
    return values[i] + (values[i + 1] - values[i]) * smoothstep(u)[0][:, None]


def footprints(steps: int, step_length: float, step_width: float) -> tuple[tuple[str, float, float], ...]:
    """The footprints (foot, x, y) in W: the initial stance (left, right), then where steps 1..steps land."""
    out = [("left", 0.0, step_width), ("right", 0.0, 0.0)]
    for k in range(1, steps + 1):
        foot = "left" if k % 2 else "right"
        out.append((foot, min(k, steps - 1) * step_length, step_width if foot == "left" else 0.0))
    return tuple(out)


def walk(steps: int, step_length: float, step_time: float, double_time: float, step_width: float,
         com_height: float, sole: Sole, *, second_sole: Sole | None = None, lift: float = 0.05,
         rest: float = 2.0, com0: tuple[float, float] | None = None, dt: float = 0.005, g: float = G0,
         horizon: float = HORIZON) -> Walk:
    """A straight walk of `steps` steps (module docstring). sole: the right sole rectangle in its frame;
    second_sole: the left one (default sole.mirrored()); rest: the initial and final double support, s
    (> double_time); com0: the CoM's starting (x, y) in W (default: the middle of the sole centres)."""
    if steps < 1 or min(step_time, double_time, dt, com_height) <= 0.0 or rest <= double_time:
        raise ValueError("walk: needs steps >= 1, step_time, double_time, dt, com_height > 0 and rest > double_time")
    left = sole.mirrored() if second_sole is None else second_sole
    prints = footprints(steps, step_length, step_width)
    centre = {"right": sole.centre, "left": left.centre}
    zmp_at = [np.array([x, y]) + centre[foot] for foot, x, y in prints]   # each footprint's sole centre
    start = 0.5 * (zmp_at[0] + zmp_at[1]) if com0 is None else np.asarray(com0, dtype=float)

    # phases and ZMP knots: hold the start, then one sole centre per single support, then the final middle
    phases, step_list = [(0.0, "double")], []
    times, values = [0.0, rest - double_time], [start, start]
    t = rest
    for k in range(1, steps + 1):
        (foot, xa, ya), (support, *_), (_, xb, yb) = prints[k - 1], prints[k], prints[k + 1]
        move = (Constant((xa, ya, 0.0)), Blend((xb - xa, yb - ya, 0.0), t, t + step_time),
                Lift((0.0, 0.0, lift), t, t + step_time))
        step_list.append(Step(foot, support, t, t + step_time, (xa, ya), (xb, yb), Sum(move)))
        phases += [(t, support), (t + step_time, "double")]
        times += [t, t + step_time]
        values += [zmp_at[k], zmp_at[k]]
        t += step_time + (double_time if k < steps else rest)
    times += [t - rest + double_time, t]
    end = 0.5 * (zmp_at[-1] + zmp_at[-2])
    values += [end, end]
    knots = (np.array(times), np.array(values))
    duration = t

    # each foot over the whole walk: its initial footprint plus the moves of its steps
    feet = {foot: Sum((Constant((x, y, 0.0)),) + tuple(m for s in step_list if s.foot == foot
                                                       for m in s.curve.parts[1:])) for foot, x, y in prints[:2]}

    gains = preview_gains(dt, com_height, g, horizon)
    n = int(math.ceil(duration / dt - 1e-9))              # grid nodes 0..n cover [0, duration]
    grid = np.arange(n + 1 + gains.f.size) * dt           # the walk, then the preview beyond its end
    xs, us = preview_track(gains, _knot_curve(*knots, grid), start)
    d = np.zeros((4, n + 1, 3))
    d[:3, :, :2] = xs[:, :n + 1]                          # x, x', x'' of both axes
    d[3, :, :2] = us[:n + 1]                              # x''' = u
    d[0, :, 2] = com_height
    return Walk(com=Sampled(0.0, dt, d), footprints=prints, steps=tuple(step_list), phases=tuple(phases), feet=feet,
                duration=duration, gains=gains, zmp_knots=knots)


def stance(model, theta0=None) -> dict:
    """walk's robot keywords from a loaded model (ifpc.runtime.load) standing at theta0 (default its manifest
    posture) on its right foot: step_width and com_height (m), sole, second_sole, com0 (the CoM's (x, y))."""
    robot = model.manifest.robot
    theta0 = np.asarray(robot.posture if theta0 is None else theta0, dtype=float)
    base, _ = model.base_pose(theta0)
    lf = base @ model.extremity(robot.second_foot, theta0, np.zeros(model.nj)).pose
    if abs(lf[0, 3]) > 1e-3 or abs(lf[2, 3]) > 1e-3 or not np.allclose(lf[:3, :3], np.eye(3), atol=1e-3):
        raise ValueError(f"{model.name}: the second foot is not flat beside the support foot (pose {lf[:3, 3]})")
    r = np.asarray(model.com(theta0), dtype=float)
    return {"step_width": float(lf[1, 3]), "com_height": float(r[2]), "sole": robot.sole,
            "second_sole": robot.second_sole, "com0": (float(r[0]), float(r[1]))}
