"""Time curves in R^3 for the motion generator: constants, rest-to-rest blends, ramped ellipses.

A curve maps times t (N,) to its derivative stack (4, N, 3): value, 1st, 2nd and 3rd time
derivative. Every analytic curve is built from septic smoothstep blends s(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7
(s(0) = 0, s(1) = 1, and s', s'', s''' vanish at both ends), so all references are C3:
position, velocity, acceleration and jerk are continuous, at rest where a blend starts.

    com = Constant(r0) + Ellipse(u=(0.025, 0, 0), v=(0, 0, 0.05), period=2.0, t0=0.0, ramp_in=2.0)
    com.derivs(t)            # (4, N, 3)

`Sampled` interpolates a derivative stack given on a uniform grid (a planned quantity such as the
angular momentum of a kinematic plan) by septic Hermite pieces: C3 as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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

    def __add__(self, other: Curve) -> Curve:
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
    start point) else 0 (the ellipse is centred on 0). A circle is an ellipse with |u| = |v|.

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
    """The sum of curves (what `a + b` builds)."""

    parts: tuple[Curve, ...]

    def derivs(self, t) -> np.ndarray:
        return sum(p.derivs(t) for p in self.parts)


def _septic_hermite() -> np.ndarray:
    """The 8 x 8 matrix from the derivatives 0..3 of p at u = 0 and at u = 1 to the coefficients
    c_0..c_7 of the septic p(u) = sum c_j u^j through them."""
    A = np.zeros((8, 8))
    for i in range(4):
        A[i, i] = math.factorial(i)                                        # d^i/du^i u^i at u = 0
        for j in range(i, 8):
            A[4 + i, j] = math.factorial(j) / math.factorial(j - i)        # d^i/du^i u^j at u = 1
    return np.linalg.inv(A)


_HERMITE = _septic_hermite()


@dataclass(frozen=True, eq=False)
class Sampled(Curve):
    """The septic Hermite interpolant of a derivative stack `d` (4, K, 3) given at t0 + k h, k = 0..K-1:
    value and first three derivatives match at every node, so the curve is C3; held at its end values
    (zero derivatives) outside [t0, t0 + (K - 1) h]."""

    t0: float
    h: float
    d: np.ndarray

    def derivs(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        K = self.d.shape[1]
        x = np.clip((t - self.t0) / self.h, 0.0, K - 1.0)
        k = np.minimum(x.astype(int), K - 2)
        u = x - k
        scale = self.h ** np.arange(4)[:, None, None]                      # d/du = h d/dt
        ends = np.concatenate([self.d[:, k] * scale, self.d[:, k + 1] * scale])
        c = np.einsum("ij,jnc->inc", _HERMITE, ends)                       # (8, N, 3) coefficients in u
        out = np.zeros((4, t.size, 3))
        for i in range(4):                                                 # d^i/dt^i = h^-i d^i/du^i
            for j in range(i, 8):
                out[i] += (math.factorial(j) / math.factorial(j - i)) * c[j] * (u ** (j - i))[:, None]
            out[i] /= self.h ** i
        outside = (t < self.t0) | (t > self.t0 + (K - 1) * self.h)
        out[1:, outside] = 0.0
        return out


@dataclass(frozen=True, eq=False)
class Moved(Curve):
    """`curve` seen from another frame and clock: R c(t + t0) + p (R (3, 3) rotation, p (3,)), e.g. a
    world-frame plan expressed in the support frame of one walking segment that starts at t0."""

    curve: Curve
    t0: float
    R: np.ndarray
    p: np.ndarray

    def derivs(self, t) -> np.ndarray:
        d = self.curve.derivs(np.atleast_1d(np.asarray(t, dtype=float)) + self.t0) @ np.asarray(self.R, float).T
        d[0] += np.asarray(self.p, dtype=float)
        return d
