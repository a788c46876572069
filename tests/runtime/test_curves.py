"""The time curves of the motion generator (ifpc.runtime.curves): C3 septic blends and their composition."""

from __future__ import annotations

import math

import numpy as np

from ifpc.runtime.curves import Constant, Ellipse, ramp, smoothstep


def test_smoothstep_ends_and_derivatives():
    s = smoothstep(np.array([-1.0, 0.0, 1.0, 2.0]))
    np.testing.assert_allclose(s[0], [0, 0, 1, 1], atol=0)
    np.testing.assert_allclose(s[1:], 0.0, atol=1e-12)
    u = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    for k in range(3):
        fd = (smoothstep(u + h)[k] - smoothstep(u - h)[k]) / (2 * h)
        np.testing.assert_allclose(fd, smoothstep(u)[k + 1], rtol=1e-6, atol=1e-6)


def test_ramp_is_time_scaled():
    t = np.linspace(0.5, 2.5, 7)
    r = ramp(t, 0.5, 2.5)
    h = 1e-6
    np.testing.assert_allclose((ramp(t + h, 0.5, 2.5)[0] - ramp(t - h, 0.5, 2.5)[0]) / (2 * h), r[1], atol=1e-7)


def test_curves_compose():
    c = Constant((1.0, 2.0, 3.0)) + Ellipse(u=(1.0, 0, 0), v=(0, 0, 1.0), period=2.0, t0=0.0, ramp_in=1.0)
    d = c.derivs(np.array([0.0, 1.5]))
    assert d.shape == (4, 2, 3)
    np.testing.assert_allclose(d[0, 0], [1, 2, 3])
    np.testing.assert_allclose(d[0, 1], [1 + math.sin(1.5 * math.pi), 2, 3 + math.cos(1.5 * math.pi)], atol=1e-15)

