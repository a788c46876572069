"""The bundled scenarios (ifpc.runtime.planning): rest at start and end, C2 blends, the paper's
amplitudes, Talos on one foot with its planned posture, and the scenario factory."""

from __future__ import annotations

import numpy as np
import pytest

from ifpc import registry
from ifpc.runtime.planning import UnknownScenario, scenario

G = 9.81
NAMES = sorted(registry.robots())
# times where a blend starts or ends (a kink in some derivative of a naive design)
BLENDS = {"paper": (2.0, 4.0, 5.5, 10.0, 12.0), "talos-one-foot": (2.0, 3.0, 4.0, 5.0, 5.5, 10.0, 12.0)}


def _pos_vel_acc(sc, t):
    """(com, ext pos...) stacked: position, velocity, acceleration at t, each (K, 3)."""
    r = sc.sample(t)
    pos = [r.com] + [e.pos for e in r.extremities.values()]
    vel = [r.com_vel] + [e.vel for e in r.extremities.values()]
    acc = [r.com_acc] + [e.acc for e in r.extremities.values()]
    return np.array(pos), np.array(vel), np.array(acc)


# ----------------------------------------------------------------------------- at rest
@pytest.mark.parametrize("name", NAMES)
def test_starts_at_rest(scenarios, compiled, name):
    sc = scenarios[name]
    model = compiled(registry.robots()[name])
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


# ----------------------------------------------------------------------------- API
def test_unknown_scenario_lists_the_valid_ones():
    with pytest.raises(UnknownScenario, match=r"unknown scenario 'dance' \(valid: one-foot, paper, talos-one-foot, talos-walk, walk\)"):
        scenario("dance")


def test_scale_multiplies_the_com_oscillation(compiled):
    m = compiled("hrp2_sagittal")
    a, b = scenario("paper", m), scenario("paper", m, scale=2.0)
    r0 = a.sample(0.0).com
    np.testing.assert_allclose(b.sample(3.3).com - r0, 2 * (a.sample(3.3).com - r0), atol=1e-15)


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
