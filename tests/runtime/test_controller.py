"""The IFPC controller (runtime/c/ifpc.c through ifpc.runtime.controller) on the rigid model, no simulator.

Every model quantity the checks compare against (D21, vC2, D11, Jacobians, poses) comes from
the generated model functions loaded independently with ifpc.runtime.load.
"""

from __future__ import annotations

import ctypes
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from ifpc.runtime.controller import (CField, Controller, Dim, FieldType, Flag, Gains, JointSet, Phase, Reference,
                                    Status, Struct, TickResult, Vector, c_layout, c_struct_type)

ROOT = Path(__file__).resolve().parents[2]
HRP2 = ROOT / "generated" / "hrp2_sagittal"
TALOS = ROOT / "generated" / "talos_rf"
FOLDERS = {"hrp2_sagittal": HRP2, "talos_rf": TALOS}


@pytest.fixture(scope="module", params=list(FOLDERS))
def ctl(request) -> Controller:
    return Controller(FOLDERS[request.param])


@pytest.fixture(scope="module")
def talos() -> Controller:
    return Controller(TALOS)


@pytest.fixture(scope="module")
def hrp2() -> Controller:
    return Controller(HRP2)


# -- helpers ------------------------------------------------------------------------

def step_rigid(theta, dtheta, ddtheta, dt):
    """The rigid robot with perfect joint tracking: ddtheta held over the period, integrated exactly."""
    return theta + dt * dtheta + 0.5 * dt * dt * ddtheta, dtheta + dt * ddtheta


def random_state(c: Controller, rng, spread=0.15, speed=0.5):
    theta = np.clip(c.posture + rng.uniform(-spread, spread, c.nj), c.theta_min, c.theta_max)
    return theta, rng.normal(0.0, speed, c.nj)


def random_reference(c: Controller, rng) -> Reference:
    ref = c.hold_reference()
    ref.Q = rng.normal(0.0, 20.0, c.nt)
    ref.iQ = rng.normal(0.0, 5.0, c.nt)
    ref.iiQ = ref.iiQ + rng.normal(0.0, 1.0, c.nt)
    ref.ext_vel = rng.normal(0.0, 0.1, ref.ext_vel.shape)
    ref.ext_acc = rng.normal(0.0, 1.0, ref.ext_acc.shape)
    ref.ext_pose[:, :3, 3] += rng.normal(0.0, 0.02, (c.ne, 3))
    ref.posture = ref.posture + rng.normal(0.0, 0.05, c.nj)
    return ref


def closed_form(a: np.ndarray, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """x(t) = expm(a t) x0 for a diagonalisable a (distinct poles), one row per time."""
    w, v = np.linalg.eig(a)
    coef = np.linalg.solve(v, x0.astype(complex))
    return np.real(np.array([v @ (coef * np.exp(w * tt)) for tt in t]))


def second_foot_twist_in_s(c: Controller, theta, dtheta):
    """Twist of the second foot in S (velocity of its origin ; angular velocity), from the model functions."""
    m = c.model
    pose_b, jac_b = m.base_pose(theta)
    rot = pose_b[:3, :3]
    foot = m.extremity(c.extremity_names[c.second_foot], theta, dtheta)
    tw_b = jac_b @ dtheta
    rel = foot.jac @ dtheta[foot.joints]
    v = tw_b[:3] + np.cross(tw_b[3:], rot @ foot.pose[:3, 3]) + rot @ rel[:3]
    w = tw_b[3:] + rot @ rel[3:]
    return np.r_[v, w]


def second_foot_pose_in_s(c: Controller, theta):
    pose_b, _ = c.model.base_pose(theta)
    return pose_b @ c.model.extremity(c.extremity_names[c.second_foot], theta, np.zeros(c.nj)).pose


def singular_hrp2_support(c: Controller) -> np.ndarray:
    """A configuration in the joint limits where D21_RF of the planar HRP-2 is exactly singular.

    Along (hip, knee, ankle) = (-k/2, k, -k/2), det D21_RF changes sign close to the straight
    leg k = 0 (between 0 and 0.01 for the bundled model); bisection brings it to rounding level.
    """
    s = c.support_joints

    def config(k):
        th = c.posture.copy()
        th[s] = [-k / 2, k, -k / 2]  # hip, knee, ankle in theta order
        return th

    def det(k):
        return np.linalg.det(c.model.d21(config(k))[:, s])

    ks = np.linspace(0.0, 0.3, 301)
    signs = np.sign([det(k) for k in ks])
    change = np.nonzero(signs[:-1] != signs[1:])[0]
    if not len(change):
        pytest.fail("det D21_RF keeps its sign along the bent-knee path: no singular configuration to test")
    lo, hi = ks[change[0]], ks[change[0] + 1]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if np.sign(det(mid)) == np.sign(det(lo)):
            lo = mid
        else:
            hi = mid
    return config(0.5 * (lo + hi))


# -- structure ------------------------------------------------------------------------

def test_joint_sets():
    h, t = Controller(HRP2), Controller(TALOS)
    assert [h.joint_names[j] for j in h.support_joints] == ["hip", "knee", "ankle"]
    assert h.second_foot is None and h.posture_joints == []
    assert t.support_joints == list(range(24, 30))  # leg_right_1..6
    assert t.extremity_names[t.second_foot] == "left_foot"
    assert t.second_foot_joints == list(range(18, 24))
    assert [t.joint_names[j] for j in t.posture_joints] == ["head_1_joint", "head_2_joint"]


def test_structs_are_built_from_the_library_layout(ctl):
    """The ctypes structs are ifpc_layout's fields, in order, with the library's offsets and sizes; their fields are
    those of Gains, Reference and TickResult, and the selectors reach the library through the enums."""
    lib = ctl.lib
    for which, T, cls in ((Struct.GAINS, ctl._gains_t, Gains), (Struct.REF, ctl._ref_t, Reference),
                          (Struct.OUT, ctl._out_t, TickResult)):
        layout = c_layout(lib, which)
        assert [f.name for f in layout] == [n for n, _ in T._fields_]
        assert {f.name for f in layout} == {f.name for f in fields(cls)}
        assert ctypes.sizeof(T) == lib.ifpc_sizeof(int(which))
        for f in layout:
            assert (getattr(T, f.name).offset, getattr(T, f.name).size) == (f.offset, f.size)
            assert f.shape == () or f.type == FieldType.REAL
    out = {f.name: f for f in c_layout(lib, Struct.OUT)}
    assert out["flags"].type == FieldType.UNSIGNED and out["status"].type == FieldType.INT and out["status"].shape == ()
    assert out["theta_ref"].shape == (ctl.nj,) and out["ext_err"].shape == (max(ctl.ne, 1), ctl.nt)
    assert c_layout(lib, Struct.STATE) == []  # opaque
    assert ctl.lib.ifpc_sizeof(int(Struct.STATE)) > 0 and ctl.lib.ifpc_sizeof(9) == 0
    assert [ctl.lib.ifpc_dim(int(d)) for d in Dim] == [ctl.nj, ctl.nt, ctl.ne, int(ctl.planar)]
    assert ctl._joint_set(JointSet.SUPPORT) == ctl.support_joints and ctl.lib.ifpc_model_vector(len(Vector), None) == 1


def test_layout_drift_fails_loudly(hrp2):
    """A binding that disagrees with the library (another real type, a field the Python side lacks) does not load."""
    layout = c_layout(hrp2.lib, Struct.GAINS)
    wrong_real = ctypes.c_float if hrp2.real == "double" else ctypes.c_double
    with pytest.raises(RuntimeError, match="differs from the C layout"):
        c_struct_type("ifpc_gains_t", layout, wrong_real, hrp2.lib.ifpc_sizeof(int(Struct.GAINS)))
    with pytest.raises(RuntimeError, match="differs from the C layout"):
        c_struct_type("ifpc_gains_t", layout, hrp2._creal, hrp2.lib.ifpc_sizeof(int(Struct.GAINS)) + 8)
    shifted = [replace(f, offset=f.offset + 8) if f.name == "kJ_v" else f for f in layout]
    with pytest.raises(RuntimeError, match="differs from the C layout"):
        c_struct_type("ifpc_gains_t", shifted, hrp2._creal, hrp2.lib.ifpc_sizeof(int(Struct.GAINS)))
    saved = hrp2._layout[Struct.OUT]
    try:
        hrp2._layout[Struct.OUT] = saved + [CField("new_output", 0, 8, FieldType.REAL, (1,))]
        with pytest.raises(RuntimeError, match="only in C \\['new_output'\\]"):
            hrp2._check_fields()
        hrp2._layout[Struct.OUT] = saved + [CField("new_mode", 0, 4, FieldType.INT, ())]
        with pytest.raises(RuntimeError):
            hrp2._check_fields()
    finally:
        hrp2._layout[Struct.OUT] = saved
    hrp2._check_fields()


def test_hold_is_at_rest(ctl):
    ctl.reset(ctl.posture)
    res = ctl.tick(ctl.posture, np.zeros(ctl.nj), ctl.hold_reference())
    assert res.status == Status.OK and res.flags == Flag.NONE
    assert np.abs(res.ddtheta_ref).max() < 1e-9
    np.testing.assert_allclose(res.theta_ref, ctl.posture, atol=1e-12)
    np.testing.assert_allclose(res.wrench, ctl.model.g2(ctl.posture), atol=1e-9)


# -- (a) the inertial force law, eqs. 19-20 ----------------------------------------------

def test_a_ddtheta_reproduces_inertial_force(ctl):
    """D21 ddtheta + vC2 = uF, and uF is eq. 20 recomputed from the references and the model."""
    rng = np.random.default_rng(1)
    m, g, dt = ctl.model, ctl.gains, ctl.dt
    worst = 0.0
    for _ in range(20):
        theta0, dtheta0 = random_state(ctl, rng)
        ctl.reset(theta0, dtheta0)
        ref = random_reference(ctl, rng)
        theta = np.clip(theta0 + rng.normal(0.0, 0.01, ctl.nj), ctl.theta_min, ctl.theta_max)
        dtheta = dtheta0 + rng.normal(0.0, 0.1, ctl.nj)
        res = ctl.tick(theta, dtheta, ref)
        assert res.status == Status.OK, (res.status, res.rcond_support)
        # eq. 20 on the first tick after reset: trapezoidal integral of h_S, rectangle third integral
        h0, h = m.momentum(theta0, dtheta0), m.momentum(theta, dtheta)
        com = m.com(theta)
        lin = [0, 2] if ctl.planar else [0, 1, 2]
        iiq = 0.5 * dt * (h0 + h)
        iiq[: len(lin)] = ctl.mass * com[lin]
        e2 = ref.iiQ - iiq
        uf = ref.Q + g.kF_v * (ref.iQ - h) + g.kF_p * e2 + g.kF_i * dt * e2
        np.testing.assert_allclose(res.uF, uf, rtol=0, atol=1e-9)
        np.testing.assert_allclose(res.iiQ, iiq, rtol=0, atol=1e-12)
        resid = m.d21(theta) @ res.ddtheta_ref + m.vc2(theta, dtheta) - res.uF
        worst = max(worst, np.abs(resid).max())
        np.testing.assert_allclose(res.wrench, res.uF + m.g2(theta), rtol=0, atol=1e-9)
        np.testing.assert_allclose(res.wrench_pred, res.wrench, rtol=0, atol=1e-9)
    assert worst < 1e-9, worst


def test_a_extremity_and_posture_laws(ctl):
    """Eqs. 16-17: J ddtheta + J' dtheta = uP for every free extremity; posture PD on the joints in no chain."""
    rng = np.random.default_rng(2)
    m, g = ctl.model, ctl.gains
    for _ in range(10):
        theta, dtheta = random_state(ctl, rng)
        ctl.reset(theta, dtheta)
        ref = random_reference(ctl, rng)
        res = ctl.tick(theta, dtheta, ref)
        assert res.status == Status.OK and not (res.flags & Flag.EXT_DAMPED)
        t = m.terms(theta, dtheta)
        nt = ctl.nt
        for e in range(ctl.ne):
            jac = t["ext_jac"][e * nt:(e + 1) * nt]
            pose = t["ext_pose"][4 * e:4 * e + 4]
            acc = jac @ res.ddtheta_ref + t["ext_jdot_dtheta"][e * nt:(e + 1) * nt]
            err6 = np.r_[ref.ext_pose[e, :3, 3] - pose[:3, 3], so3_log(ref.ext_pose[e, :3, :3] @ pose[:3, :3].T)]
            err = err6[[0, 2, 4]] if ctl.planar else err6
            up = ref.ext_acc[e] + g.kP_v[e] * (ref.ext_vel[e] - jac @ dtheta) + g.kP_p[e] * err
            np.testing.assert_allclose(res.ext_err[e], err, atol=1e-12)
            np.testing.assert_allclose(acc, up, rtol=0, atol=1e-8)
        for j in ctl.posture_joints:
            want = g.kJ_p[j] * (ref.posture[j] - theta[j]) - g.kJ_v[j] * dtheta[j]
            assert abs(res.ddtheta_ref[j] - want) < 1e-12


def so3_log(r: np.ndarray) -> np.ndarray:
    c = np.clip((np.trace(r) - 1) / 2, -1, 1)
    v = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.linalg.norm(v)
    th = np.arctan2(s, c)
    return v if s < 1e-15 else v * th / s


def test_a_null_space_posture_talos(talos):
    """The redundant hands group (12 rows, 16 joints): the posture term acts only in the null space."""
    rng = np.random.default_rng(3)
    c, m = talos, talos.model
    theta, dtheta = random_state(c, rng)
    c.reset(theta, dtheta)
    ref = random_reference(c, rng)
    a = c.tick(theta, dtheta, ref)
    ref2 = ref.copy()
    ref2.posture = ref.posture + rng.normal(0.0, 0.3, c.nj)
    c.reset(theta, dtheta)
    b = c.tick(theta, dtheta, ref2)
    t = m.terms(theta, dtheta)
    hands = [c.extremity_names.index("right_hand"), c.extremity_names.index("left_hand")]
    jac = np.vstack([t["ext_jac"][6 * e:6 * e + 6] for e in hands])
    diff = b.ddtheta_ref - a.ddtheta_ref
    cols = sorted(set(c.extremity_joints["right_hand"]) | set(c.extremity_joints["left_hand"]))
    assert np.abs(diff[cols]).max() > 1e-3           # the posture did change the arm joints ...
    assert np.abs(jac @ diff).max() < 1e-9           # ... without disturbing the hands


def _hands_group(c: Controller, theta, dtheta):
    """(joint indices, stacked 12 x n Jacobian) of Talos' hands group, from the model functions."""
    t = c.model.terms(theta, dtheta)
    cols = sorted(set(c.extremity_joints["right_hand"]) | set(c.extremity_joints["left_hand"]))
    hands = [c.extremity_names.index("right_hand"), c.extremity_names.index("left_hand")]
    jac = np.vstack([t["ext_jac"][6 * e:6 * e + 6] for e in hands])[:, cols]
    return cols, jac


def _null_basis(jac):
    u, sv, vt = np.linalg.svd(jac)
    return vt[np.sum(sv > 1e-10 * sv[0]):].T


@pytest.mark.parametrize("inertia", [True, False])
def test_a_null_space_metric(talos, inertia):
    """Of all the accelerations that realise the hands' tasks, the controller takes the one closest to
    the posture term dd0 in the metric W = D11 + diag(armature) (least kinetic energy; W = I without
    inertia weighting): N^T W (ddtheta - dd0) = 0 over the group's joints, N a basis of null(J)."""
    c, m = talos, talos.model
    g = c.default_gains()
    g.inertia_weighted = inertia
    c.gains = g
    try:
        rng = np.random.default_rng(8)
        for _ in range(5):
            theta, dtheta = random_state(c, rng, spread=0.1)
            c.reset(theta, dtheta)
            ref = random_reference(c, rng)
            ref.posture = theta.copy()  # at the posture: no joint-limit push, unit limit weights
            res = c.tick(theta, dtheta, ref)
            assert res.status == Status.OK and not (res.flags & Flag.EXT_DAMPED)
            cols, jac = _hands_group(c, theta, dtheta)
            dd0 = -g.kJ_v[cols] * dtheta[cols]
            w = m.mass_matrix(theta)[np.ix_(cols, cols)] + np.diag(g.armature[cols]) if inertia else np.eye(len(cols))
            n = _null_basis(jac)
            assert n.shape[1] == len(cols) - 12
            opt = n.T @ w @ (res.ddtheta_ref[cols] - dd0)
            assert np.abs(opt).max() < 1e-8 * max(1.0, np.abs(res.ddtheta_ref).max()), opt
    finally:
        c.gains = c.default_gains()


def test_a_joint_limit_avoidance(talos):
    """An elbow 0.02 rad from its limit (inside its band) is pushed away in the null space and weighted out
    of the task, which the other joints carry: the hands' accelerations are those without avoidance."""
    c = talos
    g0 = c.default_gains()
    j = c.joint_names.index("arm_right_4_joint")
    band = 0.1 * (c.theta_max - c.theta_min)
    np.testing.assert_allclose(g0.limit_band, band)
    theta = c.posture.copy()
    theta[j] = c.theta_max[j] - 0.02
    dtheta = np.zeros(c.nj)
    cols, jac = _hands_group(c, theta, dtheta)
    out = {}
    try:
        for name, kl, wl in (("off", 0.0, 0.0), ("push", g0.kL_p[j], 0.0), ("on", g0.kL_p[j], g0.limit_weight)):
            g = c.default_gains()
            g.kL_p[:] = kl
            g.limit_weight = wl
            c.gains = g
            c.reset(theta)
            ref = c.hold_reference()
            ref.posture = c.posture.copy()  # the elbow's posture reference is 0.5 rad away: the band is not capped
            res = c.tick(theta, dtheta, ref)
            assert res.status == Status.OK
            out[name] = res.ddtheta_ref
    finally:
        c.gains = c.default_gains()
    # the elbow's null-space target: the posture PD plus the push, away from the limit
    dd0 = g0.kJ_p[j] * (c.posture[j] - theta[j]) - g0.kL_p[j] * (band[j] - 0.02)
    for name in ("push", "on"):
        np.testing.assert_allclose(jac @ out[name][cols], jac @ out["off"][cols], atol=1e-9)  # tasks unchanged
    assert out["push"][j] < out["off"][j] - 1.0                 # pushed away from the upper limit
    assert abs(out["on"][j] - dd0) < 0.2 * abs(out["push"][j] - dd0)  # weighted out: it keeps its target


def test_limit_gains_are_checked(talos):
    c = talos
    c.reset(c.posture)
    for field, value in (("limit_band", -0.1), ("limit_band", 10.0), ("kL_p", np.nan), ("armature", -1.0),
                         ("limit_weight", -1.0)):
        g = c.default_gains()
        if isinstance(getattr(g, field), np.ndarray):
            getattr(g, field)[12] = value
        else:
            setattr(g, field, value)
        c.gains = g
        assert c.tick(c.posture, np.zeros(c.nj), c.hold_reference()).status == Status.BAD_ARG, field
    c.gains = c.default_gains()
    g = c.gains
    g.limit_band = None   # None: the C default
    c.gains = g
    np.testing.assert_array_equal(c.gains.limit_band, c.default_gains().limit_band)


@pytest.mark.slow
def test_b_talos_one_foot_on_the_rigid_robot(talos):
    """The whole talos-one-foot scenario (18 s) on the rigid robot with perfect joint tracking, the swing
    foot's S-frame reference moved into B with the base twist and its acceleration differenced over a
    tick (as the MuJoCo harness does): every tick OK, the joints >= 0.1 rad inside their limits through
    the hand circles, hands and lifted foot within 1 mm of their references."""
    from ifpc.runtime.planning import scenario
    from ifpc.runtime.references import controller_reference

    c, m = talos, talos.model
    sc = scenario("talos-one-foot", m)
    c.reset(sc.theta0)
    theta, dtheta, prev = sc.theta0.copy(), np.zeros(c.nj), None
    margin, err_hand, err_foot = np.inf, 0.0, 0.0
    refs = sc.sample_many(sc.times())
    for r in refs:
        _, jb = m.base_pose(theta)
        tw = jb @ dtheta
        base_acc = None if prev is None else (tw - prev) / sc.dt
        prev = tw
        res = c.tick(theta, dtheta, controller_reference(r, m, theta, dtheta, base_acc=base_acc))
        assert res.status == Status.OK, (r.t, res.status)
        margin = min(margin, np.min(np.minimum(theta - c.theta_min, c.theta_max - theta)))
        if r.t >= 4.0:
            err_hand = max(err_hand, np.abs(res.ext_err[:2, :3]).max())
        if r.t >= 3.5:
            err_foot = max(err_foot, np.abs(res.ext_err[2, :3]).max())
        theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, sc.dt)
    assert margin > 0.1, margin
    assert err_hand < 1e-3 and err_foot < 1e-3, (err_hand, err_foot)


# -- torque mode, eq. 13 ------------------------------------------------------------------

def test_torque_mode(ctl):
    rng = np.random.default_rng(4)
    m = ctl.model
    for _ in range(10):
        theta, dtheta = random_state(ctl, rng)
        ctl.reset(theta, dtheta)
        res = ctl.tick(theta, dtheta, random_reference(ctl, rng))
        assert res.ok
        tau = m.mass_matrix(theta) @ res.ddtheta_ref + m.bias(theta, dtheta) + m.gravity(theta)
        np.testing.assert_allclose(res.tau, tau, rtol=0, atol=1e-9)


# -- (b) closed loop on the rigid robot ----------------------------------------------------

HAND = {"hrp2_sagittal": "hand", "talos_rf": "right_hand"}


def test_b_hand_error_decays_with_pd_time_constant(ctl):
    """A 3 cm initial hand error follows e'' + kP_v e' + kP_p e = 0 (underdamped, wn = 8, zeta = 0.6)."""
    c, m, dt = ctl, ctl.model, ctl.dt
    wn, zeta = 8.0, 0.6
    g = c.default_gains()
    g.kP_p[:] = wn * wn
    g.kP_v[:] = 2 * zeta * wn
    c.gains = g
    try:
        theta, dtheta = c.posture.copy(), np.zeros(c.nj)
        c.reset(theta)
        ref = c.hold_reference()
        e = c.extremity_names.index(HAND[c.name])
        ref.ext_pose[e, 0, 3] += 0.03
        n = 240
        err = []
        for _ in range(n):
            pose = m.terms(theta, dtheta)["ext_pose"][4 * e:4 * e + 4]
            err.append(ref.ext_pose[e, :3, 3] - pose[:3, 3])
            res = c.tick(theta, dtheta, ref)
            assert res.status == Status.OK
            theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, dt)
        err = np.array(err)
        t = np.arange(n) * dt
        cont = closed_form(np.array([[0, 1], [-wn * wn, -2 * zeta * wn]]), np.array([0.03, 0.0]), t)[:, 0]
        # the same second-order law sampled every dt with the acceleration held (what the loop does)
        x, disc = np.array([0.03, 0.0]), []
        for _ in range(n):
            disc.append(x[0])
            u = -wn * wn * x[0] - 2 * zeta * wn * x[1]
            x = np.array([x[0] + dt * x[1] + 0.5 * dt * dt * u, x[1] + dt * u])
        assert np.abs(err[:, 0] - cont).max() < 0.02 * 0.03      # continuous closed form, within 2 % of e0
        assert np.abs(err[:, 0] - np.array(disc)).max() < 2e-5   # sampled closed form, within 20 um
        assert np.abs(err[:, 1:]).max() < 1e-4                   # the other rows stay put
        assert abs(err[-1, 0]) < 1e-4                            # settled after 1.2 s
    finally:
        c.gains = c.default_gains()


def test_b_com_error_decays_under_pid(ctl):
    """A 1 cm initial CoM error follows the third-order law of eq. 20 with poles -4, -5, -6."""
    c, m, dt = ctl, ctl.model, ctl.dt
    g = c.default_gains()
    g.kF_v[:], g.kF_p[:], g.kF_i[:] = 15.0, 74.0, 120.0  # (s + 4)(s + 5)(s + 6)
    c.gains = g
    try:
        theta, dtheta = c.posture.copy(), np.zeros(c.nj)
        c.reset(theta)
        ref = c.hold_reference()
        d = 0.01
        ref.iiQ[0] += c.mass * d  # move the CoM reference 1 cm forward
        x_ref = m.com(theta)[0] + d
        n = 400
        err, ang = [], []
        for _ in range(n):
            err.append(x_ref - m.com(theta)[0])
            res = c.tick(theta, dtheta, ref)
            assert res.status == Status.OK
            ang.append(res.iQ[c.nt // 2:])
            theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, dt)
        err = np.array(err)
        t = np.arange(n) * dt
        a = np.array([[0, 1, 0], [0, 0, 1], [-120.0, -74.0, -15.0]])
        cont = closed_form(a, np.array([0.0, c.mass * d, 0.0]), t)[:, 1] / c.mass  # e2 / m_T
        assert np.abs(err - cont).max() < 0.02 * d
        assert abs(err[-1]) < 2e-4
    finally:
        c.gains = c.default_gains()


# -- (c) double support ---------------------------------------------------------------

def test_c_double_support_second_foot_still(talos):
    """In double support the second foot's twist in S is zero (1e-9) for the dtheta_ref of every tick."""
    c, m, dt = talos, talos.model, talos.dt
    rng = np.random.default_rng(5)
    # random states: the constraint holds whatever the incoming velocity
    for _ in range(10):
        theta, dtheta = random_state(c, rng)
        c.reset(theta, dtheta)
        ref = random_reference(c, rng)
        res = c.tick(theta, dtheta, ref, phase=Phase.DOUBLE)
        assert res.status == Status.OK and res.flags & Flag.PHASE_SWITCH
        assert np.abs(second_foot_twist_in_s(c, theta, res.dtheta_ref)).max() < 1e-9
        assert np.abs(res.closure_vel).max() < 1e-9
        resid = m.d21(theta) @ res.ddtheta_ref + m.vc2(theta, dtheta) - res.uF
        assert np.abs(resid).max() < 1e-9

    # closed loop: a 1 cm squat in double support, rigid robot with perfect tracking
    theta, dtheta = c.posture.copy(), np.zeros(c.nj)
    c.reset(theta)
    ref = c.hold_reference()
    ref.iiQ[2] -= c.mass * 0.01
    foot0 = second_foot_pose_in_s(c, theta)
    worst = 0.0
    for _ in range(200):
        res = c.tick(theta, dtheta, ref, phase=Phase.DOUBLE)
        assert res.status == Status.OK
        worst = max(worst, np.abs(second_foot_twist_in_s(c, theta, res.dtheta_ref)).max())
        theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, dt)
    assert worst < 1e-9
    assert m.com(theta)[2] < m.com(c.posture)[2] - 0.008  # it did squat
    # velocity-level constraint: the pose drifts only by the integration error
    assert np.abs(second_foot_pose_in_s(c, theta)[:3, 3] - foot0[:3, 3]).max() < 1e-4


def test_c_drift_correction(talos):
    """kC_p > 0 pulls the second foot back to its contact pose: the O(dt^2) drift of the pure velocity constraint goes."""
    c, dt = talos, talos.dt
    drift = {}
    try:
        for kc in (0.0, 20.0):
            g = c.default_gains()
            g.kC_p[:] = kc
            c.gains = g
            theta, dtheta = c.posture.copy(), np.zeros(c.nj)
            c.reset(theta)
            ref = c.hold_reference()
            ref.iiQ[0] += c.mass * 0.01
            ref.iiQ[2] -= c.mass * 0.01
            foot0 = second_foot_pose_in_s(c, theta)
            for _ in range(300):
                res = c.tick(theta, dtheta, ref, phase=Phase.DOUBLE)
                assert res.status == Status.OK
                theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, dt)
            drift[kc] = np.abs(second_foot_pose_in_s(c, theta)[:3, 3] - foot0[:3, 3]).max()
    finally:
        c.gains = c.default_gains()
    assert drift[0.0] > 1e-6 and drift[20.0] < 1e-7, drift


def test_c_phase_switch_is_smooth(talos):
    """Single -> double -> single: theta_ref is continuous (no step beyond the ticks around it)."""
    c, m, dt = talos, talos.model, talos.dt
    theta, dtheta = c.posture.copy(), np.zeros(c.nj)
    c.reset(theta)
    ref = c.hold_reference()
    f = c.second_foot
    steps, prev, phases = [], None, []
    for k in range(300):
        phase = Phase.DOUBLE if 50 <= k < 200 else Phase.SINGLE
        if k == 50:
            ref.iiQ[2] -= c.mass * 0.01            # squat during double support
        if k == 200:                               # lift-off: the swing foot holds its pose and velocity in B
            t = m.terms(theta, dtheta)
            ref.ext_pose[f] = t["ext_pose"][4 * f:4 * f + 4]
            ref.ext_vel[f] = t["ext_jac"][6 * f:6 * f + 6] @ dtheta
        res = c.tick(theta, dtheta, ref, phase=phase)
        assert res.ok
        phases.append(bool(res.flags & Flag.PHASE_SWITCH))
        if prev is not None:
            steps.append(np.abs(res.theta_ref - prev).max())
        prev = res.theta_ref
        theta, dtheta = step_rigid(theta, dtheta, res.ddtheta_ref, dt)
    assert [k for k, p in enumerate(phases) if p] == [50, 200]
    steps = np.array(steps)                        # steps[k - 1]: theta_ref(k) - theta_ref(k - 1)
    for k in (50, 200):
        around = np.r_[steps[k - 6:k - 1], steps[k:k + 5]].max()
        assert steps[k - 1] <= 1.5 * around + 1e-6, (k, steps[k - 1], around)
    assert steps.max() < 5e-3                      # < 1 rad/s anywhere


def test_c_second_foot_reference_ignored_in_double_support(talos):
    c = talos
    c.reset(c.posture)
    ref = c.hold_reference()
    ref.ext_pose[c.second_foot] = np.nan
    assert c.tick(c.posture, np.zeros(c.nj), ref, phase=Phase.DOUBLE).status == Status.OK
    assert c.tick(c.posture, np.zeros(c.nj), ref, phase=Phase.SINGLE).status == Status.BAD_INPUT


def test_c_double_support_without_second_foot(hrp2):
    hrp2.reset(hrp2.posture)
    res = hrp2.tick(hrp2.posture, np.zeros(hrp2.nj), hrp2.hold_reference(), phase=Phase.DOUBLE)
    assert res.status == Status.BAD_ARG


# -- (d) singular and bad inputs --------------------------------------------------------

def test_d_singular_support_is_damped(hrp2):
    c, m = hrp2, hrp2.model
    theta = singular_hrp2_support(c)
    s = c.support_joints
    sv = np.linalg.svd(m.d21(theta)[:, s], compute_uv=False)
    assert sv[-1] / sv[0] < 1e-12
    c.reset(theta)
    ref = c.hold_reference()
    ref.iiQ[0] += c.mass * 0.01
    res = c.tick(theta, np.zeros(c.nj), ref)
    assert res.status == Status.DAMPED and res.flags & Flag.SUPPORT_DAMPED
    assert res.rcond_support < c.gains.rcond_support
    for a in (res.theta_ref, res.dtheta_ref, res.ddtheta_ref, res.tau, res.wrench, res.wrench_pred):
        assert np.all(np.isfinite(a))
    assert np.abs(res.ddtheta_ref).max() < 1e3
    # the straight leg (knee at its limit 0) is ill-conditioned too
    straight = c.posture.copy()
    straight[s] = 0.0
    c.reset(straight)
    res = c.tick(straight, np.zeros(c.nj), c.hold_reference())
    assert res.status == Status.DAMPED and np.all(np.isfinite(res.ddtheta_ref))
    # and the posture is not
    c.reset(c.posture)
    assert c.tick(c.posture, np.zeros(c.nj), c.hold_reference()).status == Status.OK


def test_d_straight_leg_talos_is_damped(talos):
    c = talos
    straight = c.posture.copy()
    straight[c.support_joints] = 0.0
    c.reset(straight)
    res = c.tick(straight, np.zeros(c.nj), c.hold_reference())
    assert res.status == Status.DAMPED
    assert all(np.all(np.isfinite(a)) for a in (res.theta_ref, res.ddtheta_ref, res.tau))


def _bad_cases(c: Controller, theta, dtheta, ref):
    """(name, theta, dtheta, ref, base_pose, expected status) for every rejected input."""
    nan_t = theta.copy(); nan_t[1] = np.nan
    inf_d = dtheta.copy(); inf_d[-1] = np.inf
    low = theta.copy(); low[0] = c.theta_min[0] - 0.1
    high = theta.copy(); high[-1] = c.theta_max[-1] + 0.1
    r_nan = ref.copy(); r_nan.Q[0] = np.nan
    r_inf = ref.copy(); r_inf.ext_acc[0, 0] = -np.inf
    r_pose = ref.copy(); r_pose.ext_pose[0, :3, :3] *= 1.1      # not a rotation
    r_post = ref.copy(); r_post.posture[0] = np.nan
    bp_nan = np.eye(4); bp_nan[0, 3] = np.nan
    return [
        ("nan theta", nan_t, dtheta, ref, None, Status.BAD_INPUT),
        ("inf dtheta", theta, inf_d, ref, None, Status.BAD_INPUT),
        ("nan Q_ref", theta, dtheta, r_nan, None, Status.BAD_INPUT),
        ("inf ext_acc", theta, dtheta, r_inf, None, Status.BAD_INPUT),
        ("non-rigid pose", theta, dtheta, r_pose, None, Status.BAD_INPUT),
        ("nan posture", theta, dtheta, r_post, None, Status.BAD_INPUT),
        ("nan base pose", theta, dtheta, ref, bp_nan, Status.BAD_INPUT),
        ("below limit", low, dtheta, ref, None, Status.OUT_OF_LIMITS),
        ("above limit", high, dtheta, ref, None, Status.OUT_OF_LIMITS),
    ]


def test_d_bad_inputs_leave_references_unchanged(ctl):
    c, dt = ctl, ctl.dt
    theta, dtheta = c.posture.copy(), np.zeros(c.nj)
    c.reset(theta)
    ref = c.hold_reference()
    ref.ext_pose[0, 0, 3] += 0.02
    for _ in range(5):
        good = c.tick(theta, dtheta, ref)
        theta, dtheta = step_rigid(theta, dtheta, good.ddtheta_ref, dt)
    twin = c.snapshot()
    for name, th, dth, r, bp, want in _bad_cases(c, theta, dtheta, ref):
        before = c.snapshot()
        res = c.tick(th, dth, r, base_pose=bp)
        assert res.status == want, name
        assert c.snapshot() == before, name              # memory untouched
        np.testing.assert_array_equal(res.theta_ref, good.theta_ref, err_msg=name)
        np.testing.assert_array_equal(res.dtheta_ref, good.dtheta_ref, err_msg=name)
        np.testing.assert_array_equal(res.ddtheta_ref, good.ddtheta_ref, err_msg=name)
        for a in (res.theta_ref, res.dtheta_ref, res.ddtheta_ref, res.tau, res.wrench):
            assert np.all(np.isfinite(a)), name
    # the next valid tick is the one the controller would have computed without the bad ones
    after = c.tick(theta, dtheta, ref)
    c.restore(twin)
    clean = c.tick(theta, dtheta, ref)
    np.testing.assert_array_equal(after.theta_ref, clean.theta_ref)
    # bad gains and phase
    g = c.gains
    g.kF_v[0] = np.nan
    c.gains = g
    assert c.tick(theta, dtheta, ref).status == Status.BAD_ARG
    c.gains = c.default_gains()
    r = ref.copy()
    r.phase = 7
    with pytest.raises(ValueError):
        c.tick(theta, dtheta, r)


def test_d_limit_tolerance(hrp2):
    c = hrp2
    c.reset(c.posture)
    theta = c.posture.copy()
    theta[1] = c.theta_min[1] - 0.5 * c.gains.limit_tol  # knee a hair below 0: within the tolerance
    assert c.tick(theta, np.zeros(c.nj), c.hold_reference()).ok


def test_base_pose_error(talos):
    c = talos
    c.reset(c.posture)
    pose, _ = c.model.base_pose(c.posture)
    res = c.tick(c.posture, np.zeros(c.nj), c.hold_reference(), base_pose=pose)
    assert res.status == Status.OK and np.abs(res.base_err).max() < 1e-12
    tilted = pose.copy()
    a = 0.01
    tilted[:3, :3] = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]) @ pose[:3, :3]
    tilted[0, 3] += 0.002
    res = c.tick(c.posture, np.zeros(c.nj), c.hold_reference(), base_pose=tilted)
    np.testing.assert_allclose(res.base_err, [0.002, 0, 0, a, 0, 0], atol=1e-12)


def test_integrate_from_measured(hrp2):
    c = hrp2
    g = c.default_gains()
    g.integrate_measured = True
    c.gains = g
    try:
        c.reset(c.posture)
        rng = np.random.default_rng(7)
        theta, dtheta = random_state(c, rng, spread=0.05)
        res = c.tick(theta, dtheta, c.hold_reference())
        np.testing.assert_allclose(res.dtheta_ref, dtheta + c.dt * res.ddtheta_ref, atol=1e-15)
        np.testing.assert_allclose(res.theta_ref, theta + c.dt * res.dtheta_ref, atol=1e-15)
    finally:
        c.gains = c.default_gains()
