"""The motion generator (ifpc.runtime.motion): rest at start and end, C2 blends, the paper's
amplitudes, eq. 3-5 consistency (Q_inertial = d/dt iQ, iQ = d/dt iiQ) and the ZMP of eq. 6."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ifpc.runtime.motion import (
    SCENARIOS, Constant, Ellipse, UnknownScenario, ramp, scenario, smoothstep,
)

G = 9.81
NAMES = sorted(SCENARIOS)
# times where a blend starts or ends (a kink in some derivative of a naive design)
BLENDS = {"paper": (2.0, 4.0, 5.5, 10.0, 12.0), "talos-one-foot": (2.0, 3.0, 4.0, 5.0, 5.5, 10.0, 12.0)}


@pytest.fixture(scope="module")
def scenarios(compiled):
    return {n: scenario(n, compiled(SCENARIOS[n][1])) for n in NAMES}


def _pos_vel_acc(sc, t):
    """(com, ext pos...) stacked: position, velocity, acceleration at t, each (K, 3)."""
    r = sc.sample(t)
    pos = [r.com] + [e.pos for e in r.extremities.values()]
    vel = [r.com_vel] + [e.vel for e in r.extremities.values()]
    acc = [r.com_acc] + [e.acc for e in r.extremities.values()]
    return np.array(pos), np.array(vel), np.array(acc)


# ----------------------------------------------------------------------------- blends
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


# ----------------------------------------------------------------------------- at rest
@pytest.mark.parametrize("name", NAMES)
def test_starts_at_rest(scenarios, compiled, name):
    sc = scenarios[name]
    model = compiled(SCENARIOS[name][1])
    ref = sc.sample(0.0)
    np.testing.assert_allclose(ref.com, model.com(sc.theta0), atol=1e-12)   # position offset 0
    for v in (ref.com_vel, ref.com_acc, ref.L_G, ref.dL_G):
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    zero = np.zeros(model.nj)
    base, _ = model.base_pose(sc.theta0)
    for name_e, e in ref.extremities.items():
        pose = model.extremity(name_e, sc.theta0, zero).pose
        if e.frame == "S":
            pose = base @ pose
        np.testing.assert_allclose(e.pos, pose[:3, 3], atol=1e-12)
        np.testing.assert_allclose(e.rot, pose[:3, :3], atol=1e-12)
        for v in (e.vel, e.acc, e.omega, e.domega):
            np.testing.assert_allclose(v, 0.0, atol=1e-12)
    # at rest the reference ground wrench is the model's gravity wrench, and the momentum is 0
    np.testing.assert_allclose(ref.Q_RF, model.g2(sc.theta0), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ref.Q_inertial, 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.iQ, model.momentum(sc.theta0, zero), atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_com_at_rest_after_12s(scenarios, name):
    sc = scenarios[name]
    rest = sc.sample(12.0).com
    for t in np.linspace(12.0, sc.duration, 61):
        r = sc.sample(t)
        np.testing.assert_allclose(r.com, rest, atol=1e-12)
        for v in (r.com_vel, r.com_acc, r.com_jerk, r.Q_inertial, r.iQ):
            np.testing.assert_allclose(v, 0.0, atol=1e-12)
    if name == "paper":   # back at the initial CoM
        np.testing.assert_allclose(rest, sc.sample(0.0).com, atol=1e-12)


# ----------------------------------------------------------------------------- smoothness
@pytest.mark.parametrize("name", NAMES)
def test_analytic_derivatives_match_finite_differences(scenarios, name):
    sc = scenarios[name]
    h = 1e-5
    for t in np.linspace(0.1, sc.duration - 0.1, 37):
        p0, v0, a0 = _pos_vel_acc(sc, t)
        pp, vp, ap = _pos_vel_acc(sc, t + h)
        pm, vm, am = _pos_vel_acc(sc, t - h)
        np.testing.assert_allclose((pp - pm) / (2 * h), v0, atol=1e-8)
        np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-7)
        r, rp, rm = sc.sample(t), sc.sample(t + h), sc.sample(t - h)
        np.testing.assert_allclose((rp.com_acc - rm.com_acc) / (2 * h), r.com_jerk, atol=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_c2_at_blend_points(scenarios, name):
    """Second derivatives from positions only, one-sided on each side of every blend point, agree."""
    sc = scenarios[name]
    h = 1e-4
    for tb in BLENDS[name]:
        p = {k: _pos_vel_acc(sc, tb + k * h)[0] for k in range(-2, 3)}
        right = (p[2] - 2 * p[1] + p[0]) / h**2
        left = (p[0] - 2 * p[-1] + p[-2]) / h**2
        _, v0, a0 = _pos_vel_acc(sc, tb)
        np.testing.assert_allclose(right, a0, atol=2e-3, err_msg=f"t = {tb}")
        np.testing.assert_allclose(left, a0, atol=2e-3, err_msg=f"t = {tb}")
        # and the analytic acceleration itself is continuous there (jerk bounded: O(h) jump)
        _, _, a_hi = _pos_vel_acc(sc, tb + 1e-9)
        _, _, a_lo = _pos_vel_acc(sc, tb - 1e-9)
        np.testing.assert_allclose(a_hi, a_lo, atol=1e-6, err_msg=f"t = {tb}")


def test_c2_at_start(scenarios):
    """From t = 0 the second difference of position is the (zero) acceleration: no jump at rest."""
    for sc in scenarios.values():
        h = 1e-3
        p = [_pos_vel_acc(sc, k * h)[0] for k in range(3)]
        np.testing.assert_allclose((p[2] - 2 * p[1] + p[0]) / h**2, 0.0, atol=1e-3)


# ----------------------------------------------------------------------------- the paper's motion
def test_paper_amplitudes_in_steady_part(scenarios):
    sc = scenarios["paper"]
    r0 = sc.sample(0.0).com
    ts = np.linspace(2.0, 10.0, 8001)
    c = sc.com_derivs(ts)[0] - r0
    assert c[:, 0].max() == pytest.approx(0.025, abs=1e-9)
    assert c[:, 0].min() == pytest.approx(-0.025, abs=1e-9)
    # z amplitude 0.05 about a centre 5 cm below the initial CoM (the top of the ellipse is r_G(0))
    assert c[:, 2].max() == pytest.approx(0.0, abs=1e-9)
    assert c[:, 2].min() == pytest.approx(-0.10, abs=1e-9)
    np.testing.assert_allclose(c[:, 1], 0.0, atol=1e-15)
    # the paper's eq. 21 exactly: x = 0.025 sin(pi t), z = 0.05 cos(pi t) about that centre
    np.testing.assert_allclose(c[:, 0], 0.025 * np.sin(np.pi * ts), atol=1e-12)
    np.testing.assert_allclose(c[:, 2] + 0.05, 0.05 * np.cos(np.pi * ts), atol=1e-12)
    # L_G = 0 throughout
    for t in (1.0, 3.3, 7.7, 15.0):
        r = sc.sample(t)
        np.testing.assert_allclose(r.L_G, 0.0, atol=0)
        np.testing.assert_allclose(r.dL_G, 0.0, atol=0)


def test_paper_amplitude_grows_over_first_period(scenarios):
    sc = scenarios["paper"]
    r0 = sc.sample(0.0).com
    early = np.abs(sc.com_derivs(np.linspace(0, 0.5, 51))[0] - r0).max(axis=0)
    assert early[0] < 0.025 * 0.2 and early[2] < 0.05 * 0.2


def test_paper_hands(scenarios, compiled):
    sc = scenarios["paper"]
    model = compiled("hrp2_sagittal")
    (name,) = sc.extremities
    p0 = model.extremity(name, sc.theta0, np.zeros(model.nj)).pose[:3, 3]
    for t in np.linspace(0.0, 4.0, 41):   # held still until 4 s
        e = sc.sample(t).extremities[name]
        assert e.frame == "B"
        np.testing.assert_allclose(e.pos, p0, atol=1e-15)
        np.testing.assert_allclose(e.vel, 0.0, atol=1e-15)
        np.testing.assert_allclose(e.acc, 0.0, atol=1e-15)
    for t in np.linspace(5.5, 16.5, 23):  # a 5 cm circle in x-z of B, period 1.5 s
        e = sc.sample(t).extremities[name]
        d = e.pos - p0
        assert abs(d[1]) < 1e-15
        assert np.hypot(d[0], d[2]) == pytest.approx(0.05, abs=1e-12)
        np.testing.assert_allclose(sc.sample(t + 1.5).extremities[name].pos, e.pos, atol=1e-12)
        assert np.linalg.norm(e.vel) == pytest.approx(0.05 * 2 * np.pi / 1.5, rel=1e-12)


def test_peak_zmp_paper(scenarios):
    """With L_G = 0 the 2.5 cm, 2 s, 0.81 m CoM swing puts the desired ZMP ~4.5 cm from RF (not Fig. 10's 3.5)."""
    sc = scenarios["paper"]
    ts = np.linspace(2.0, 10.0, 4001)
    peak = max(abs(r.zmp[0]) for r in sc.sample_many(ts))
    x0, _, z0 = sc.sample(0.0).com
    swing = 0.025 * (1 + (z0 - 0.05) * np.pi**2 / G)   # x_G - z_G ddx_G / g at sin = 1, cos = 0
    assert 0.043 < swing < 0.047
    assert peak == pytest.approx(abs(x0) + swing, rel=0.01)   # the swing is about the initial CoM


# ----------------------------------------------------------------------------- talos-one-foot
def test_talos_one_foot_plan(scenarios, compiled):
    sc = scenarios["talos-one-foot"]
    model = compiled("talos_rf")
    assert [sc.phase(t) for t in (0.0, 1.99, 2.0, 17.0)] == ["double", "double", "single", "single"]
    assert sc.sample(1.0).phase == "double"
    # CoM over the centre of the right sole from 2 s to 3 s, at the initial height
    r0 = sc.sample(0.0).com
    for t in (2.0, 2.5, 3.0):
        np.testing.assert_allclose(sc.sample(t).com, [0.0, 0.0, r0[2]], atol=1e-12)
    # the ellipse: half the paper's amplitudes, in x-z
    c = sc.com_derivs(np.linspace(5.0, 10.0, 5001))[0]
    assert c[:, 0].max() == pytest.approx(0.0125, abs=1e-9)
    assert c[:, 2].max() - r0[2] == pytest.approx(0.0, abs=1e-9)
    assert c[:, 2].min() - r0[2] == pytest.approx(-0.05, abs=1e-9)
    np.testing.assert_allclose(c[:, 1], 0.0, atol=1e-15)
    # the left foot: in S, on the ground until 2 s, 5 cm up from 3 s, flat
    foot0 = sc.sample(0.0).extremities["left_foot"]
    assert foot0.frame == "S"
    assert abs(foot0.pos[2]) < 1e-3 and foot0.pos[1] == pytest.approx(0.17, abs=0.01)
    np.testing.assert_allclose(sc.sample(2.0).extremities["left_foot"].pos, foot0.pos, atol=1e-15)
    for t in (3.0, 9.0, 18.0):
        f = sc.sample(t).extremities["left_foot"]
        np.testing.assert_allclose(f.pos - foot0.pos, [0, 0, 0.05], atol=1e-12)
        np.testing.assert_allclose(f.vel, 0.0, atol=1e-12)
    # hands still until 4 s, then 5 cm circles in the x-z plane of B, the start their lowest point
    ts = np.linspace(5.5, 18.0, 2001)
    for hand in ("right_hand", "left_hand"):
        p0 = model.extremity(hand, sc.theta0, np.zeros(model.nj)).pose[:3, 3]
        np.testing.assert_allclose(sc.sample(3.9).extremities[hand].pos, p0, atol=1e-15)
        p = sc.extremities[hand].pos.derivs(ts)[0] - (p0 + [0.0, 0.0, 0.05])
        np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 2]), 0.05, atol=1e-12)
        np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-15)
        np.testing.assert_allclose(sc.sample(7.0).extremities[hand].pos, p0, atol=1e-12)   # two turns later
        e = sc.sample(7.0 + 1.5 / 4).extremities[hand]  # a quarter turn: behind the centre, moving up (as in paper)
        np.testing.assert_allclose(e.pos - p0, [-0.05, 0.0, 0.05], atol=1e-12)
        assert e.vel[2] > 0 and abs(e.vel[0]) < 1e-12
    # the arms' null-space posture: theta0, blended over [0, 1.9] s into a planned one (hand chains only)
    moved = {model.joint_names[j] for j in np.flatnonzero(np.abs(sc.posture_target - sc.theta0) > 1e-9)}
    chains = {model.joint_names[j] for h in ("right_hand", "left_hand") for j in model.extremity_joints[h]}
    assert moved and moved <= chains
    np.testing.assert_array_equal(sc.sample(0.0).posture, sc.theta0)
    np.testing.assert_allclose(sc.sample(1.9).posture, sc.posture_target, atol=1e-15)
    np.testing.assert_allclose(sc.sample(12.0).posture, sc.posture_target, atol=1e-15)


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


# ----------------------------------------------------------------------------- API
def test_unknown_scenario_lists_the_valid_ones():
    with pytest.raises(UnknownScenario, match=r"unknown scenario 'walk' \(valid: paper, talos-one-foot\)"):
        scenario("walk")


def test_scale_multiplies_the_com_oscillation(compiled):
    m = compiled("hrp2_sagittal")
    a, b = scenario("paper", m), scenario("paper", m, scale=2.0)
    r0 = a.sample(0.0).com
    np.testing.assert_allclose(b.sample(3.3).com - r0, 2 * (a.sample(3.3).com - r0), atol=1e-15)


def test_sample_many_matches_sample(scenarios):
    for sc in scenarios.values():
        ts = [0.0, 1.234, 4.5, 11.0, 17.995]
        for a, b in zip(sc.sample_many(ts), (sc.sample(t) for t in ts)):
            for f in ("com", "com_acc", "Q_RF", "iiQ", "iiiQ", "zmp"):
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
            assert a.phase == b.phase
            for n in a.extremities:
                np.testing.assert_array_equal(a.extremities[n].pos, b.extremities[n].pos)


def test_reference_stays_within_the_leg_reach(scenarios, compiled):
    """The CoM never rises above its initial height: the sagittal HRP-2 reaches only ~4.9 cm higher
    with the knee straight (singular), so an ellipse centred on r_G(0) would be unreachable."""
    for sc in scenarios.values():
        z = sc.com_derivs(np.linspace(0, sc.duration, 3601))[0][:, 2]
        assert z.max() <= sc.sample(0.0).com[2] + 1e-12
    m = compiled("hrp2_sagittal")
    th = scenarios["paper"].theta0.copy()
    th[:3] = [-0.03, 0.0, 0.0]   # leg straight and upright: about the highest CoM there is
    assert m.com(th)[2] < scenarios["paper"].sample(0.0).com[2] + 0.05


def test_centred_ellipse_option(compiled):
    sc = scenario("paper", compiled("hrp2_sagittal"), centred=True)
    r0 = sc.sample(0.0).com
    ts = np.linspace(2.0, 10.0, 8001)
    c = sc.com_derivs(ts)[0] - r0
    np.testing.assert_allclose(c[:, 2], 0.05 * np.cos(np.pi * ts), atol=1e-12)
    np.testing.assert_allclose(sc.sample(0.0).com_acc, 0.0, atol=1e-12)


def test_curves_compose():
    c = Constant((1.0, 2.0, 3.0)) + Ellipse(u=(1.0, 0, 0), v=(0, 0, 1.0), period=2.0, t0=0.0, ramp_in=1.0)
    d = c.derivs(np.array([0.0, 1.5]))
    assert d.shape == (4, 2, 3)
    np.testing.assert_allclose(d[0, 0], [1, 2, 3])
    np.testing.assert_allclose(d[0, 1], [1 + math.sin(1.5 * math.pi), 2, 3 + math.cos(1.5 * math.pi)], atol=1e-15)


# ----------------------------------------------------------------------------- controller references
def _rot(axis, a):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def test_extremity_in_base_matches_finite_differences():
    """S -> B conversion: p_B(t) = R(t)^T (p(t) - o(t)) etc., differentiated numerically."""
    from ifpc.runtime.motion import ExtremityRef, extremity_in_base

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
    from ifpc.runtime.motion import ExtremityRef, extremity_in_base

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
    m = compiled(SCENARIOS[name][1])
    zero = np.zeros(m.nj)
    ref = sc.reference(0.0, m, sc.theta0, zero)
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
    r = sc.reference(7.0, m, sc.theta0, zero)
    e = sc.sample(7.0).extremities[m.extremity_names[0]]
    rows = [0, 2, 4] if m.planar else list(range(6))
    np.testing.assert_allclose(r.ext_vel[0], e.twist[rows])


def test_controller_reference_with_the_measured_base(scenarios, compiled):
    """What the MuJoCo harness gives (ifpc.sim): the S-frame swing foot is moved into B with the measured
    base pose, twist and acceleration (not the kinematic ones); B-frame hands are passed as they are; the
    posture is the sample's unless given."""
    from ifpc.runtime.motion import controller_reference, extremity_in_base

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
    m = compiled(SCENARIOS[name][1])
    ctl = ctl_mod.Controller(m.folder, sc.dt)
    ctl.reset(sc.theta0)
    th, dth = sc.theta0.copy(), np.zeros(m.nj)
    for k in range(int(round(1.0 / sc.dt))):
        t = k * sc.dt
        res = ctl.tick(th, dth, sc.reference(t, m, th, dth))
        assert res.ok, res.status
        if k == 0:
            np.testing.assert_allclose(res.wrench, sc.sample(0.0).Q_RF, atol=1e-6)
        th, dth = res.theta_ref, res.dtheta_ref
    assert np.linalg.norm(m.com(th) - sc.sample(1.0).com) < 1e-3
