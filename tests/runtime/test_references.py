"""The references of a motion (ifpc.runtime.references): eq. 3-5 consistency (Q_inertial = d/dt iQ,
iQ = d/dt iiQ), the ground wrench and ZMP of eq. 2 and 6, and the controller's Reference of a sample."""

from __future__ import annotations

import numpy as np
import pytest

from ifpc import registry
from ifpc.runtime.references import ExtremityRef, controller_reference, extremity_in_base

G = 9.81
NAMES = sorted(registry.robots())


# ----------------------------------------------------------------------------- eq. 3-6
@pytest.mark.parametrize("name", NAMES)
def test_integral_terms_are_consistent(scenarios, name):
    """Q_inertial = d/dt iQ (eq. 3-4), iQ = d/dt iiQ (eq. 4-5), iiQ = d/dt iiiQ."""
    sc = scenarios[name]
    h = 1e-4
    for t in np.linspace(0.2, sc.duration - 0.2, 29):
        r, rp, rm = sc.sample(t), sc.sample(t + h), sc.sample(t - h)
        scale = np.maximum(np.abs(r.Q_inertial), 1.0)
        np.testing.assert_allclose((rp.iQ - rm.iQ) / (2 * h), r.Q_inertial, atol=1e-5 * scale.max())
        np.testing.assert_allclose((rp.iiQ - rm.iiQ) / (2 * h), r.iQ, atol=1e-6)
        np.testing.assert_allclose((rp.iiiQ - rm.iiiQ) / (2 * h), r.iiQ, atol=1e-6)
    r0 = sc.sample(0.0)
    ang = slice(2, 3) if sc.planar else slice(3, 6)
    np.testing.assert_allclose(r0.iiQ[ang], 0.0, atol=0)
    np.testing.assert_allclose(r0.iiiQ, 0.0, atol=0)
    # linear part of iiQ is m r_G (eq. 5)
    r = sc.sample(3.3)
    lin = r.iiQ[:2] if sc.planar else r.iiQ[:3]
    np.testing.assert_allclose(lin, sc.mass * (r.com[[0, 2]] if sc.planar else r.com), rtol=1e-14)


def test_integral_matches_dense_quadrature(scenarios):
    """The angular part of iiQ against a dense trapezoid of r_G x m dr_G."""
    sc = scenarios["paper"]
    ts = np.linspace(0.0, 7.3, 200001)
    c = sc.com_derivs(ts)
    f = np.cross(c[0], sc.mass * c[1])[:, 1]
    ref = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(ts))
    assert sc.sample(7.3).iiQ[2] == pytest.approx(ref, abs=1e-7)


@pytest.mark.parametrize("name", NAMES)
def test_wrench_and_zmp_closed_form(scenarios, name):
    """Q_RF = (m (ddr + g e_z) ; r x m (ddr + g e_z)) with L_G = 0, and eq. 6 gives
    x_zmp = x_G - z_G ddx_G / (g + ddz_G) (and the same in y)."""
    sc = scenarios[name]
    m = sc.mass
    for t in np.linspace(0.0, sc.duration, 73):
        r = sc.sample(t)
        x, y, z = r.com
        ax, ay, az = r.com_acc
        f = m * np.array([ax, ay, az + G])
        tau = np.cross(r.com, f)
        full = np.concatenate([f, tau])
        want = full[[0, 2, 4]] if sc.planar else full
        np.testing.assert_allclose(r.Q_RF, want, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(r.Q_RF, r.Q_inertial + r.g2, rtol=1e-14, atol=1e-12)
        zx = x - z * ax / (G + az)
        zy = y - z * ay / (G + az)
        # eq. 6: tau_RF = r_RF,zmp x f + tau_zmp has a solution with tau_zmp along z only
        tau_zmp = tau - np.cross([zx, zy, 0.0], f)
        np.testing.assert_allclose(tau_zmp[:2], 0.0, atol=1e-9)
        np.testing.assert_allclose(r.zmp, [zx, zy], atol=1e-12)


def test_sample_many_matches_sample(scenarios):
    for sc in scenarios.values():
        ts = [0.0, 1.234, 4.5, 11.0, 17.995]
        for a, b in zip(sc.sample_many(ts), (sc.sample(t) for t in ts)):
            for f in ("com", "com_acc", "Q_RF", "iiQ", "iiiQ", "zmp"):
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
            assert a.phase == b.phase
            for n in a.extremities:
                np.testing.assert_array_equal(a.extremities[n].pos, b.extremities[n].pos)


# ----------------------------------------------------------------------------- controller references
def _rot(axis, a):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def test_extremity_in_base_matches_finite_differences():
    """S -> B conversion: p_B(t) = R(t)^T (p(t) - o(t)) etc., differentiated numerically."""
    ax_b, ax_f = np.array([0.3, -0.5, 0.8]), np.array([-0.2, 0.9, 0.1])

    def base(t):   # pose, twist (v_o ; w) and its derivative, in S axes
        a, da, dda = 0.4 * np.sin(t), 0.4 * np.cos(t), -0.4 * np.sin(t)
        o = np.array([0.1 * t, 0.2 * np.sin(2 * t), 1.0 + 0.05 * t**2])
        vo = np.array([0.1, 0.4 * np.cos(2 * t), 0.1 * t])
        ao = np.array([0.0, -0.8 * np.sin(2 * t), 0.1])
        n = ax_b / np.linalg.norm(ax_b)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _rot(ax_b, a), o
        return T, np.concatenate([vo, da * n]), np.concatenate([ao, dda * n])

    def foot(t):
        b, db, ddb = 0.7 * t**2, 1.4 * t, 1.4
        n = ax_f / np.linalg.norm(ax_f)
        p = np.array([np.cos(t), 0.3 * t, np.sin(3 * t)])
        v = np.array([-np.sin(t), 0.3, 3 * np.cos(3 * t)])
        a = np.array([-np.cos(t), 0.0, -9 * np.sin(3 * t)])
        return ExtremityRef("f", "S", p, v, a, _rot(ax_f, b), db * n, ddb * n)

    def in_b(t):
        T, tw, ac = base(t)
        return extremity_in_base(foot(t), T, tw, ac)

    t, h = 0.7, 1e-5
    e, ep, em = in_b(t), in_b(t + h), in_b(t - h)
    assert e.frame == "B"
    np.testing.assert_allclose((ep.pos - em.pos) / (2 * h), e.vel, atol=1e-8)
    np.testing.assert_allclose((ep.vel - em.vel) / (2 * h), e.acc, atol=1e-7)
    dR = (ep.rot - em.rot) / (2 * h)
    W = dR @ e.rot.T   # [w_B]x, the angular velocity of the frame relative to B, in B axes
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], e.omega, atol=1e-8)
    np.testing.assert_allclose((ep.omega - em.omega) / (2 * h), e.domega, atol=1e-7)
    T, _, _ = base(t)
    np.testing.assert_allclose(T[:3, :3] @ e.pos + T[:3, 3], foot(t).pos, atol=1e-15)


def test_swing_foot_in_base_agrees_with_the_model(compiled, scenarios):
    """The left foot's S-frame state of a moving Talos, converted with the kinematic base twist,
    equals what model.extremity says in B."""
    m = compiled("talos_rf")
    rng = np.random.default_rng(3)
    th = scenarios["talos-one-foot"].theta0 + 0.05 * rng.standard_normal(m.nj)
    dth = 0.3 * rng.standard_normal(m.nj)

    def foot_S(q):
        B, _ = m.base_pose(q)
        return B @ m.extremity("left_foot", q, np.zeros(m.nj)).pose

    h = 1e-6
    P, Pp, Pm = foot_S(th), foot_S(th + h * dth), foot_S(th - h * dth)
    dP = (Pp - Pm) / (2 * h)
    W = dP[:3, :3] @ P[:3, :3].T
    e_S = ExtremityRef("left_foot", "S", P[:3, 3], dP[:3, 3], np.zeros(3), P[:3, :3], np.array([W[2, 1], W[0, 2], W[1, 0]]),
                       np.zeros(3))
    B, J = m.base_pose(th)
    e_B = extremity_in_base(e_S, B, J @ dth)
    x = m.extremity("left_foot", th, dth)
    np.testing.assert_allclose(e_B.pos, x.pose[:3, 3], atol=1e-12)
    np.testing.assert_allclose(e_B.rot, x.pose[:3, :3], atol=1e-12)
    np.testing.assert_allclose(e_B.twist, x.jac @ dth[x.joints], atol=1e-7)


@pytest.mark.parametrize("name", NAMES)
def test_controller_reference_layout(scenarios, compiled, name):
    pytest.importorskip("ifpc.runtime.controller")
    sc = scenarios[name]
    m = compiled(registry.robots()[name])
    zero = np.zeros(m.nj)
    ref = controller_reference(sc.sample(0.0), m, sc.theta0, zero)
    mr = sc.sample(0.0)
    assert ref.Q.shape == ref.iQ.shape == ref.iiQ.shape == (m.nt,)
    assert ref.ext_pose.shape == (len(m.extremity_names), 4, 4)
    assert ref.ext_vel.shape == ref.ext_acc.shape == (len(m.extremity_names), m.nt)
    np.testing.assert_array_equal(ref.Q, mr.Q_inertial)
    np.testing.assert_array_equal(ref.posture, sc.theta0)
    assert ref.phase == mr.phase
    for i, n in enumerate(m.extremity_names):   # at theta0 every reference is where the model is
        np.testing.assert_allclose(ref.ext_pose[i], m.extremity(n, sc.theta0, zero).pose, atol=1e-12)
    # a moving hand: the rows are (vel ; omega) in nt rows
    r = controller_reference(sc.sample(7.0), m, sc.theta0, zero)
    e = sc.sample(7.0).extremities[m.extremity_names[0]]
    rows = [0, 2, 4] if m.planar else list(range(6))
    np.testing.assert_allclose(r.ext_vel[0], e.twist[rows])


def test_controller_reference_with_the_measured_base(scenarios, compiled):
    """What the MuJoCo harness gives (ifpc.sim): the S-frame swing foot is moved into B with the measured
    base pose, twist and acceleration (not the kinematic ones); B-frame hands are passed as they are; the
    posture is the sample's unless given."""
    sc, m = scenarios["talos-one-foot"], compiled("talos_rf")
    mr = sc.sample(6.3)
    rng = np.random.default_rng(4)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _rot([0.1, 1.0, 0.2], 0.05), [0.01, -0.02, 0.9]
    tw, ac = rng.normal(0.0, 0.2, 6), rng.normal(0.0, 1.0, 6)
    th = sc.theta0 + 0.3  # a state the measured base does not agree with: it must not be used
    ref = controller_reference(mr, m, th, np.zeros(m.nj), base_pose=T, base_twist=tw, base_acc=ac)
    f = m.extremity_names.index("left_foot")
    e = extremity_in_base(mr.extremities["left_foot"], T, tw, ac)
    np.testing.assert_allclose(ref.ext_pose[f, :3, :3], e.rot, atol=1e-15)
    np.testing.assert_allclose(ref.ext_pose[f, :3, 3], e.pos, atol=1e-15)
    np.testing.assert_allclose(ref.ext_vel[f], e.twist, atol=1e-15)
    np.testing.assert_allclose(ref.ext_acc[f], e.accel, atol=1e-15)
    h = m.extremity_names.index("right_hand")
    np.testing.assert_allclose(ref.ext_pose[h, :3, 3], mr.extremities["right_hand"].pos, atol=0)
    np.testing.assert_allclose(ref.ext_acc[h], mr.extremities["right_hand"].accel, atol=0)
    np.testing.assert_array_equal(ref.posture, mr.posture)
    np.testing.assert_array_equal(controller_reference(mr, m, base_pose=T, base_twist=tw, posture=th).posture, th)
    # without base_acc the base is taken at rest (acceleration 0)
    still = controller_reference(mr, m, base_pose=T, base_twist=tw)
    np.testing.assert_allclose(still.ext_acc[f], extremity_in_base(mr.extremities["left_foot"], T, tw).accel,
                               atol=1e-15)


@pytest.mark.parametrize("name", NAMES)
def test_controller_ticks_on_the_reference(scenarios, compiled, name):
    """One second of open-loop ticks (the references integrated as the state): status OK, the
    desired ground wrench is Q_RF_ref, the CoM follows within a millimetre."""
    ctl_mod = pytest.importorskip("ifpc.runtime.controller")
    sc = scenarios[name]
    m = compiled(registry.robots()[name])
    ctl = ctl_mod.Controller(m.folder, sc.dt)
    ctl.reset(sc.theta0)
    th, dth = sc.theta0.copy(), np.zeros(m.nj)
    for k in range(int(round(1.0 / sc.dt))):
        t = k * sc.dt
        res = ctl.tick(th, dth, controller_reference(sc.sample(t), m, th, dth))
        assert res.ok, res.status
        if k == 0:
            np.testing.assert_allclose(res.wrench, sc.sample(0.0).Q_RF, atol=1e-6)
        th, dth = res.theta_ref, res.dtheta_ref
    assert np.linalg.norm(m.com(th) - sc.sample(1.0).com) < 1e-3
