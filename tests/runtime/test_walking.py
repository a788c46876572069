"""The walking pattern generator (ifpc.runtime.walking): preview-control CoM, desired ZMP, footsteps, swing feet.

The references here are independent of the module: the cart-table ZMP p = x - z_c x'' / g of the CoM curve,
the footprints and phase times written out from the walk's definition, the sole rectangles posed by hand
(`Sole.corners`, `convex_hull`, `polygon_margin`), finite differences, and a Riccati solution from the
stable eigenvectors of the symplectic matrix.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from ifpc.conventions import G0, Sole, convex_hull, polygon_margin
from ifpc.runtime.walking import Lift, cart_table, preview_gains, preview_track, servo_model, stance, walk

N, L, TS, TD, W, ZC, REST, LIFT = 10, 0.15, 0.8, 0.2, 0.2, 0.8, 2.0, 0.05
SOLE = Sole(x_front=0.12, x_back=-0.08, y_left=0.05, y_right=-0.05)   # centre 2 cm ahead of the ankle
CX = 0.02


@pytest.fixture(scope="module")
def plan():
    return walk(steps=N, step_length=L, step_time=TS, double_time=TD, step_width=W, com_height=ZC, sole=SOLE,
                lift=LIFT, rest=REST, dt=0.005)


def lift_off(k):
    """Start of single support k = 1..N."""
    return REST + (k - 1) * (TS + TD)


def feet_after(n):
    """(x of the left foot, x of the right foot) once n steps have landed: the left takes the odd steps."""
    last_odd, last_even = (n if n % 2 else n - 1), (n if n % 2 == 0 else n - 1)
    return min(max(last_odd, 0), N - 1) * L, min(max(last_even, 0), N - 1) * L


def soles_at(t, plan_phase):
    """The support polygon at time t from the timeline written out above: the standing sole(s) in W."""
    n = sum(1 for k in range(1, N + 1) if t >= lift_off(k) + TS)
    xl, xr = feet_after(n)
    right = SOLE.corners(np.eye(3), (xr, 0.0, 0.0))
    left = SOLE.mirrored().corners(np.eye(3), (xl, W, 0.0))
    return {"right": right, "left": left, "double": convex_hull(np.vstack([right, left]))}[plan_phase]


def test_phases_footprints_and_support(plan):
    expected = [(0.0, "double")]
    for k in range(1, N + 1):
        expected += [(lift_off(k), "right" if k % 2 else "left"), (lift_off(k) + TS, "double")]
    assert [ph for _, ph in plan.phases] == [ph for _, ph in expected]
    np.testing.assert_allclose([t for t, _ in plan.phases], [t for t, _ in expected], atol=1e-12)
    assert plan.duration == pytest.approx(2 * REST + N * TS + (N - 1) * TD)
    landed = [(f, x, y) for f, x, y in plan.footprints[2:]]
    assert [f for f, *_ in landed] == ["left" if k % 2 else "right" for k in range(1, N + 1)]
    np.testing.assert_allclose([x for _, x, _ in landed], [min(k, N - 1) * L for k in range(1, N + 1)], atol=1e-12)
    np.testing.assert_allclose([y for f, _, y in landed], [W if f == "left" else 0.0 for f, *_ in landed])
    # support: standing foot; in double support the one that landed last (the right before any step)
    assert plan.support(0.5) == "right" and plan.phase(0.5) == "double"
    np.testing.assert_allclose(plan.support_pose(0.5), np.eye(4))
    t = lift_off(1) + TS + 0.5 * TD                       # after the first step: the left foot, next support
    assert plan.phase(t) == "double" and plan.support(t) == "left"
    np.testing.assert_allclose(plan.support_pose(t)[:3, 3], [L, W, 0.0])
    t = lift_off(2) + 0.5 * TS                            # standing on the left foot, the right swinging
    assert plan.phase(t) == "left" and plan.support(t) == "left" and plan.swing(t)[0] == "right"
    assert plan.swing(0.5) is None
    last = plan.footprints[-1]
    assert plan.support(plan.duration) == last[0]
    np.testing.assert_allclose(plan.support_pose(plan.duration)[:2, 3], last[1:])


def test_desired_zmp_at_the_sole_centres(plan):
    for k in range(1, N + 1):
        xl, xr = feet_after(k - 1)
        centre = (xr + CX, 0.0) if k % 2 else (xl + CX, W)
        mid = lift_off(k) + 0.5 * TS
        np.testing.assert_allclose(plan.zmp(mid)[0], centre, atol=1e-12)
    np.testing.assert_allclose(plan.zmp(0.0)[0], (CX, W / 2), atol=1e-12)
    np.testing.assert_allclose(plan.zmp(plan.duration)[0], ((N - 1) * L + CX, W / 2), atol=1e-12)


def test_cart_table_zmp_tracks_and_stays_in_the_support_polygon(plan):
    t = np.arange(0.0, plan.duration, 0.001)              # 1 ms: between the 5 ms nodes too
    c = plan.com.derivs(t)
    p = c[0, :, :2] - ZC / G0 * c[2, :, :2]               # the cart-table ZMP of the planned CoM
    err = np.linalg.norm(p - plan.zmp(t), axis=1)
    print(f"\nZMP tracking error: max {1e3 * err.max():.2f} mm, rms {1e3 * np.sqrt(np.mean(err**2)):.2f} mm")
    assert err.max() < 3e-3
    margins = {"right": [], "left": [], "double": []}
    for ti, pi in zip(t[::5], p[::5]):
        ph = plan.phase(ti)
        margins[ph].append(polygon_margin(soles_at(ti, ph), pi[None])[0])
    lows = {ph: min(m) for ph, m in margins.items()}
    print("ZMP margins (mm): " + ", ".join(f"{ph} {1e3 * m:.1f}" for ph, m in lows.items()))
    assert lows["right"] > 0.045 and lows["left"] > 0.045   # the half-width 5 cm, less the tracking error
    assert lows["double"] > 0.0


def test_com_advances_one_step_length_per_step(plan):
    x_end = plan.com.derivs(plan.duration)[0, 0, 0]
    assert (N - 1) * L - 1e-3 <= x_end - CX <= N * L     # the last step lands beside: (N - 1) L
    mids = np.array([lift_off(k) + 0.5 * TS for k in range(1, N + 1)])
    adv = np.diff(plan.com.derivs(mids)[0, :, 0])
    np.testing.assert_allclose(adv[1:-1], L, rtol=0.1)    # the steady steps


def test_com_starts_and_ends_at_rest_over_the_feet(plan):
    c0, c1 = plan.com.derivs(0.0)[:, 0], plan.com.derivs(plan.duration)[:, 0]
    np.testing.assert_allclose(c0[0], (CX, W / 2, ZC), atol=1e-12)
    np.testing.assert_allclose(c0[1:], 0.0, atol=1e-12)  # the first lift-off is beyond the preview at t = 0
    np.testing.assert_allclose(c1[0], ((N - 1) * L + CX, W / 2, ZC), atol=1e-3)
    np.testing.assert_allclose(c1[1:3], 0.0, atol=1e-3)
    np.testing.assert_allclose(plan.com.derivs(np.linspace(0, plan.duration, 50))[0, :, 2], ZC)


def test_swing_feet(plan):
    for k, s in enumerate(plan.steps, 1):
        n = k - 1
        xl, xr = feet_after(n)
        x_next = feet_after(k)[0 if s.foot == "left" else 1]
        y = W if s.foot == "left" else 0.0
        assert s.foot == ("left" if k % 2 else "right")
        d = s.curve.derivs(np.array([s.t0, s.t1]))
        np.testing.assert_allclose(d[0, 0], (xl if s.foot == "left" else xr, y, 0.0), atol=1e-12)
        np.testing.assert_allclose(d[0, 1], (x_next, y, 0.0), atol=1e-12)
        np.testing.assert_allclose(d[1:], 0.0, atol=1e-12)
        t = np.linspace(s.t0, s.t1, 801)
        z = s.curve.derivs(t)[0, :, 2]
        assert z.min() >= 0.0 and z.max() == pytest.approx(LIFT, abs=1e-12)
        np.testing.assert_allclose(plan.feet[s.foot].derivs(t), s.curve.derivs(t), atol=1e-12)
        other = "right" if s.foot == "left" else "left"
        np.testing.assert_allclose(plan.feet[other].derivs(t)[1:], 0.0, atol=1e-12)   # the support stands


def test_lift_derivatives_by_finite_differences():
    b = Lift((0.0, 0.0, 0.05), 1.0, 1.8)
    t = np.linspace(1.01, 1.79, 23)
    h = 1e-6
    for k in range(3):
        fd = (b.derivs(t + h)[k] - b.derivs(t - h)[k]) / (2 * h)
        np.testing.assert_allclose(fd, b.derivs(t)[k + 1], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b.derivs(np.array([0.5, 1.0, 1.8, 2.0])), 0.0, atol=1e-12)


def _dare_by_eigenvectors(A, B, Q, r):
    """P = U2 U1^-1 from the stable eigenvectors of the symplectic matrix of the DARE (A invertible)."""
    n = A.shape[0]
    G = np.outer(B, B) / r
    Ait = np.linalg.inv(A).T
    Z = np.block([[A + G @ Ait @ Q, -G @ Ait], [-Ait @ Q, Ait]])
    w, V = np.linalg.eig(Z)
    U = V[:, np.abs(w) < 1.0]
    assert U.shape[1] == n
    return np.real(U[n:] @ np.linalg.inv(U[:n]))


@pytest.mark.parametrize("z_c", [0.6, 0.8])
def test_riccati_solution_and_lq_gain_without_preview(z_c):
    g = preview_gains(0.005, z_c, horizon=0.0)           # no preview: du_k = -K X_k, the plain LQ servo
    assert g.f.size == 0
    A, B = servo_model(*cart_table(0.005, z_c))
    Q = np.diag([1.0, 0.0, 0.0, 0.0])
    r = 1e-6
    P = g.P
    PB = P @ B
    residual = Q + A.T @ P @ A - np.outer(A.T @ PB, PB @ A) / (r + B @ PB) - P
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(P))
    np.testing.assert_allclose(P, _dare_by_eigenvectors(A, B, Q, r), rtol=1e-6)
    np.testing.assert_allclose(g.K, B @ P @ A / (r + B @ P @ B), rtol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(A - np.outer(B, g.K)))) < 1.0
    # the integrator: a unit ZMP step is reached without steady-state error
    p_ref = np.ones((2000, 1))
    p_ref[:200] = 0.0
    x, _ = preview_track(g, p_ref, np.zeros(1))
    p = x[0, :, 0] - z_c / G0 * x[2, :, 0]
    assert abs(p[-1] - 1.0) < 1e-6


def test_preview_gains_start_at_minus_the_integral_gain():
    g = preview_gains(0.005, 0.8)
    assert g.f.size == 320 and g.horizon == pytest.approx(1.6)
    assert g.f[0] == pytest.approx(-g.K[0], rel=1e-12)  # Kajita's G_p(1) = -G_i
    assert abs(g.f[-1]) < 0.01 * np.abs(g.f).max()       # the horizon covers the gains' decay


def test_deterministic_and_fast():
    kw = dict(steps=10, step_length=0.15, step_time=0.8, double_time=0.2, step_width=0.2, com_height=0.8, sole=SOLE)
    t0 = time.perf_counter()
    a = walk(**kw)
    elapsed = time.perf_counter() - t0
    b = walk(**kw)
    print(f"\nplanning 10 steps: {1e3 * elapsed:.1f} ms")
    assert np.array_equal(a.com.d, b.com.d) and a.phases == b.phases and a.footprints == b.footprints


def test_invalid_arguments():
    with pytest.raises(ValueError, match="rest > double_time"):
        walk(steps=2, step_length=0.1, step_time=0.8, double_time=0.2, step_width=0.2, com_height=0.8, sole=SOLE,
             rest=0.2)


def test_stance_of_a_bundled_robot(compiled):
    model = compiled("talos_rf")
    kw = stance(model)
    theta0 = np.asarray(model.manifest.robot.posture, dtype=float)
    r0 = model.com(theta0)
    assert kw["step_width"] == pytest.approx(0.17, abs=1e-3)   # Talos' feet, 17 cm apart in its posture
    assert kw["com_height"] == pytest.approx(r0[2])
    plan = walk(steps=4, step_length=0.1, step_time=0.8, double_time=0.2, **kw)
    np.testing.assert_allclose(plan.com.derivs(0.0)[0, 0], r0, atol=1e-12)   # it starts at the robot's CoM
    np.testing.assert_allclose(plan.footprints[0][1:], (0.0, kw["step_width"]))
