"""Self-consistency checks of the Pinocchio reference (ifpc.verify.reference).

Every check below uses a code path different from the one used by the reference
(own constraint elimination via Jacobian time variations, RNEA base wrench,
per-body momentum sums, finite differences, reduced Lagrangian, closed forms).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ifpc.derive.config import erd_share_dir
from ifpc.verify.reference import PinocchioReference

# example-robot-data ships files only, under <site-packages>/cmeel.prefix/share
ERD = erd_share_dir()
TALOS_URDF = ERD / "talos_data" / "robots" / "talos_reduced.urdf"
TALOS_SRDF = ERD / "talos_data" / "srdf" / "talos.srdf"

TALOS_LOCKED = {"gripper_left_joint": 0.0, "gripper_right_joint": 0.0}
TALOS_EXT = {"right_hand": "gripper_right_base_link", "left_hand": "gripper_left_base_link",
             "left_foot": "left_sole_link"}
N_STATES = 20
FD_H = 1e-6


def talos_joint_names():
    m = pin.buildModelFromUrdf(str(TALOS_URDF), pin.JointModelFreeFlyer())
    return [m.names[j] for j in range(2, m.njoints) if m.names[j] not in TALOS_LOCKED]


def make_talos(planar=False, offset=(0.0, 0.0, 0.0)):
    return PinocchioReference(TALOS_URDF, joint_names=talos_joint_names(), locked=TALOS_LOCKED,
                              support_frame="right_sole_link", support_offset=offset, base_frame="base_link",
                              extremities=TALOS_EXT, planar=planar)


@pytest.fixture(scope="module")
def talos():
    return make_talos()


@pytest.fixture(scope="module")
def states(talos):
    rng = np.random.default_rng(20240611)
    return [talos.random_state(rng) for _ in range(N_STATES)]


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


def skew_vec(S):
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


# ---------------------------------------------------------------------------
# independent constraint elimination (Jacobian time variation, LOCAL frame)
# ---------------------------------------------------------------------------

def independent_state(ref, theta, dtheta, ddtheta):
    """(q, v, vdot, N) from J_s v = 0 and J_s vdot + dJ_s v = 0, via getFrameJacobianTimeVariation."""
    model = ref.model
    data = model.createData()
    q = ref.configuration(theta)
    fid = model.getFrameId(ref.support_frame)
    off_fid = model.nframes - 1  # the support frame with offset, added by the reference
    assert model.frames[off_fid].parentFrame == fid
    iv = np.array([model.joints[model.getJointId(n)].idx_v for n in ref.joint_names])
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, off_fid, pin.ReferenceFrame.LOCAL)
    N = np.zeros((model.nv, ref.nj))
    N[iv, np.arange(ref.nj)] = 1.0
    N[:6] = -np.linalg.inv(J[:, :6]) @ J[:, iv]
    v = N @ dtheta
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    dJ = pin.getFrameJacobianTimeVariation(model, data, off_fid, pin.ReferenceFrame.LOCAL)
    a = N @ ddtheta
    a[:6] -= np.linalg.inv(J[:, :6]) @ (dJ @ v)
    return q, v, a, N


# ---------------------------------------------------------------------------
# Talos
# ---------------------------------------------------------------------------

@pytest.mark.reference
def test_talos_joint_order_and_support_placement(talos, states):
    names = talos_joint_names()
    assert talos.nj == len(names) == 30 and talos.nt == 6
    model, data = talos.model, talos.model.createData()
    for theta, _, _ in states[:5]:
        q = talos.configuration(theta)
        for i, n in enumerate(names):
            assert q[model.joints[model.getJointId(n)].idx_q] == theta[i]
        for n, val in TALOS_LOCKED.items():
            assert q[model.joints[model.getJointId(n)].idx_q] == val
        pin.framesForwardKinematics(model, data, q)
        S = data.oMf[model.getFrameId("right_sole_link")]
        assert np.abs(S.homogeneous - np.eye(4)).max() < 1e-12
    # theta within limits
    lo, hi = talos.joint_limits()
    for theta, _, _ in states:
        assert np.all(theta >= lo) and np.all(theta <= hi)


@pytest.mark.reference
def test_talos_mass_and_half_sitting_com(talos):
    assert 90.0 <= talos.mass <= 100.0
    model = talos.model
    pin.loadReferenceConfigurations(model, str(TALOS_SRDF), False)
    qhs = model.referenceConfigurations["half_sitting"]
    theta = np.array([qhs[model.joints[model.getJointId(n)].idx_q] for n in talos.joint_names])
    r = talos.com(theta)
    assert 0.8 <= r[2] <= 1.1, r
    # symmetric posture: CoM lies roughly between the feet (left foot is at +y from the right foot)
    T, _, _, _ = talos.extremity("left_foot", theta, np.zeros(talos.nj))
    Tb, _ = talos.base_pose(theta)
    left_in_S = Tb @ T
    assert abs(left_in_S[2, 3]) < 1e-3 and 0.1 < left_in_S[1, 3] < 0.3
    assert abs(r[1] - 0.5 * left_in_S[1, 3]) < 0.02


@pytest.mark.reference
def test_talos_mass_matrix_spd(talos, states):
    for theta, _, _ in states:
        D = talos.mass_matrix(theta)
        assert D.shape == (talos.nj, talos.nj)
        assert np.array_equal(D, D.T)
        assert np.linalg.eigvalsh(D).min() > 0.0


@pytest.mark.reference
def test_talos_constraint_state_matches_independent(talos, states):
    worst = 0.0
    for theta, dtheta, ddtheta in states:
        q, v, a, N = talos.state(theta, dtheta, ddtheta)
        qi, vi, ai, Ni = independent_state(talos, theta, dtheta, ddtheta)
        worst = max(worst, rel(N, Ni), rel(v, vi), rel(a, ai))
        # the support frame has zero twist and zero classical acceleration
        data = talos.model.createData()
        pin.forwardKinematics(talos.model, data, q, v, a)
        pin.updateFramePlacements(talos.model, data)
        fid = talos.model.getFrameId("right_sole_link")
        assert np.abs(pin.getFrameVelocity(talos.model, data, fid, pin.LOCAL).vector).max() < 1e-10
        assert np.abs(pin.getFrameClassicalAcceleration(talos.model, data, fid, pin.LOCAL).vector).max() < 1e-9
    assert worst < 1e-12, worst


@pytest.mark.reference
def test_talos_momentum(talos, states):
    worst = worst_bodies = 0.0
    for theta, dtheta, _ in states:
        h = talos.momentum(theta, dtheta)
        worst = max(worst, rel(h, talos.d21(theta) @ dtheta))
        # independent: sum of the bodies' spatial momenta, world frame, about the world origin (= RF)
        q, v, _, _ = talos.state(theta, dtheta)
        data = talos.model.createData()
        pin.forwardKinematics(talos.model, data, q, v)
        tot = pin.Force.Zero()
        for j in range(1, talos.model.njoints):
            tot += data.oMi[j].act(talos.model.inertias[j] * data.v[j])
        worst_bodies = max(worst_bodies, rel(h, tot.vector))
        # linear rows are m_T * d r_G / dtheta
        assert rel(h[:3], talos.mass * fd(lambda t: talos.com(theta + t * dtheta))) < 1e-7
    assert worst < 1e-12, worst
    assert worst_bodies < 1e-12, worst_bodies


def fd(f, h=FD_H):
    return (np.asarray(f(h)) - np.asarray(f(-h))) / (2.0 * h)


@pytest.mark.reference
def test_talos_ground_wrench(talos, states):
    """D21 ddtheta + vC2 + g2 = Q_RF = the RNEA root wrench (with gravity) transported to S."""
    model = talos.model
    worst = 0.0
    for theta, dtheta, ddtheta in states:
        q, v, a, _ = independent_state(talos, theta, dtheta, ddtheta)
        data = model.createData()
        tau = pin.rnea(model, data, q, v, a)
        assert rel(tau[:6], data.f[1].vector) < 1e-14
        # NB: pin.rnea does not update data.oMi; take the root placement from a separate FK pass
        fk = model.createData()
        pin.framesForwardKinematics(model, fk, q)
        Q = fk.oMi[1].act(data.f[1]).vector  # world axes, about the world origin = RF
        # the same wrench seen as the support-frame contact force: tau_base = J_b^T f_S
        pin.computeJointJacobians(model, fk, q)
        Js = pin.getFrameJacobian(model, fk, model.nframes - 1, pin.ReferenceFrame.LOCAL)
        assert rel(np.linalg.solve(Js[:, :6].T, tau[:6]), Q) < 1e-12
        lhs = talos.d21(theta) @ ddtheta + talos.vc2(theta, dtheta) + talos.g2(theta)
        worst = max(worst, rel(lhs, Q))
    assert worst < 1e-12, worst


@pytest.mark.reference
def test_talos_joint_torques(talos, states):
    """N^T rnea(q, v, vdot) = D11 ddtheta + vC1 + g1 with an independently built N and vdot."""
    model = talos.model
    worst = 0.0
    for theta, dtheta, ddtheta in states:
        q, v, a, N = independent_state(talos, theta, dtheta, ddtheta)
        tau_full = pin.rnea(model, model.createData(), q, v, a)
        tau = N.T @ tau_full
        lhs = talos.mass_matrix(theta) @ ddtheta + talos.bias(theta, dtheta) + talos.gravity(theta)
        worst = max(worst, rel(lhs, tau))
    assert worst < 1e-12, worst


@pytest.mark.reference
def test_talos_lagrangian(talos, states):
    """vC1 = dD11/dt dtheta - 1/2 d/dtheta(dtheta^T D11 dtheta) and g1 = m g0 d z_G / d theta (central FD)."""
    n = talos.nj
    worst_c = worst_g = 0.0
    for theta, dtheta, _ in states[:8]:
        dD = fd(lambda t: talos.mass_matrix(theta + t * dtheta))
        grad = np.array([
            dtheta @ fd(lambda t, k=k: talos.mass_matrix(theta + t * np.eye(n)[k])) @ dtheta for k in range(n)
        ])
        c = dD @ dtheta - 0.5 * grad
        worst_c = max(worst_c, rel(talos.bias(theta, dtheta), c))
        gz = np.array([fd(lambda t, k=k: talos.com(theta + t * np.eye(n)[k])[2]) for k in range(n)])
        worst_g = max(worst_g, rel(talos.gravity(theta), talos.mass * talos.g0 * gz))
    assert worst_c < 1e-7, worst_c
    assert worst_g < 1e-7, worst_g


@pytest.mark.reference
def test_talos_momentum_rate_fd(talos, states):
    """FD of h_S along theta(t) matches D21 ddtheta + vC2 (ddtheta = 0, and ddtheta != 0)."""
    worst0 = worst = 0.0
    for theta, dtheta, ddtheta in states:
        d_h = fd(lambda t: talos.momentum(theta + t * dtheta, dtheta))
        worst0 = max(worst0, rel(talos.vc2(theta, dtheta), d_h))
        d_h = fd(lambda t: talos.momentum(theta + t * dtheta + 0.5 * t * t * ddtheta, dtheta + t * ddtheta))
        worst = max(worst, rel(talos.d21(theta) @ ddtheta + talos.vc2(theta, dtheta), d_h))
    assert worst0 < 1e-7 and worst < 1e-7, (worst0, worst)


@pytest.mark.reference
def test_talos_base_pose(talos, states):
    worst = 0.0
    for theta, dtheta, _ in states:
        T, J = talos.base_pose(theta)
        assert J.shape == (6, talos.nj)
        dT = fd(lambda t: talos.base_pose(theta + t * dtheta)[0])
        w = skew_vec(dT[:3, :3] @ T[:3, :3].T)
        worst = max(worst, rel(J @ dtheta, np.concatenate([dT[:3, 3], w])))
    assert worst < 1e-7, worst


@pytest.mark.reference
def test_talos_extremities(talos, states):
    worst_v = worst_a = 0.0
    n = talos.nj
    chains = {"right_hand": {"torso_1_joint", "torso_2_joint"} | {f"arm_right_{i}_joint" for i in range(1, 8)},
              "left_hand": {"torso_1_joint", "torso_2_joint"} | {f"arm_left_{i}_joint" for i in range(1, 8)},
              "left_foot": {f"leg_left_{i}_joint" for i in range(1, 7)}}
    for name in TALOS_EXT:
        for theta, dtheta, _ in states:
            T, J, acc, joints = talos.extremity(name, theta, dtheta)
            assert joints == sorted(joints)
            assert {talos.joint_names[i] for i in joints} == chains[name]
            assert J.shape == (6, len(joints))
            # pose is oMB^-1 oMe
            model, data = talos.model, talos.model.createData()
            pin.framesForwardKinematics(model, data, talos.configuration(theta))
            Te = data.oMf[model.getFrameId(TALOS_EXT[name])].homogeneous
            Tb = data.oMf[model.getFrameId("base_link")].homogeneous
            assert np.abs(T - np.linalg.inv(Tb) @ Te).max() < 1e-12
            # velocity by FD of the relative pose
            dT = fd(lambda t: talos.extremity(name, theta + t * dtheta, dtheta)[0])
            vel = np.concatenate([dT[:3, 3], skew_vec(dT[:3, :3] @ T[:3, :3].T)])
            worst_v = max(worst_v, rel(J @ dtheta[joints], vel))
            # jdot_dtheta by FD of J dtheta_i
            dJv = fd(lambda t: talos.extremity(name, theta + t * dtheta, dtheta)[1] @ dtheta[joints])
            worst_a = max(worst_a, rel(acc, dJv))
            # joints off the chain do not move the extremity relative to B
            off = [k for k in range(n) if k not in joints]
            dtheta_off = np.zeros(n)
            dtheta_off[off] = dtheta[off]
            dT_off = fd(lambda t: talos.extremity(name, theta + t * dtheta_off, dtheta)[0])
            assert np.abs(dT_off).max() < 1e-9
            # the relative acceleration depends only on the chain joints' velocities
            d_on = np.zeros(n)
            d_on[joints] = dtheta[joints]
            acc_on = talos.extremity(name, theta, d_on)[2]
            assert rel(acc, acc_on) < 1e-12
    assert worst_v < 1e-7 and worst_a < 1e-7, (worst_v, worst_a)


@pytest.mark.reference
def test_talos_planar_rows_and_offset(states):
    full, planar = make_talos(), make_talos(planar=True)
    assert planar.nt == 3
    rows = [0, 2, 4]
    for theta, dtheta, ddtheta in states[:5]:
        assert np.array_equal(planar.d21(theta), full.d21(theta)[rows])
        assert np.allclose(planar.vc2(theta, dtheta), full.vc2(theta, dtheta)[rows], rtol=0, atol=1e-12)
        assert np.allclose(planar.g2(theta), full.g2(theta)[rows], rtol=0, atol=1e-12)
        assert np.allclose(planar.base_pose(theta)[1], full.base_pose(theta)[1][rows], rtol=0, atol=1e-12)
        for name in TALOS_EXT:
            p, f = planar.extremity(name, theta, dtheta), full.extremity(name, theta, dtheta)
            assert np.allclose(p[1], f[1][rows], rtol=0, atol=1e-12)
            assert np.allclose(p[2], f[2][rows], rtol=0, atol=1e-12)
    # an offset of the support point translates S: com shifts, D11 is unchanged
    off = np.array([0.05, -0.02, 0.01])
    shifted = make_talos(offset=off)
    for theta, dtheta, _ in states[:5]:
        assert np.allclose(shifted.com(theta), full.com(theta) - off, rtol=0, atol=1e-12)
        assert rel(shifted.mass_matrix(theta), full.mass_matrix(theta)) < 1e-12
        h, hs = full.momentum(theta, dtheta), shifted.momentum(theta, dtheta)
        assert np.allclose(hs[3:], h[3:] - np.cross(off, h[:3]), rtol=0, atol=1e-10)


# ---------------------------------------------------------------------------
# closed form: a hanging pendulum on a fixed foot
# ---------------------------------------------------------------------------

M_FOOT, M_BOB, L, H, IYY = 2.0, 3.0, 0.7, 1.2, 0.05


def pendulum_urdf(tmp_path, joint_type="revolute"):
    limit = '<limit lower="-2" upper="2" effort="10" velocity="10"/>' if joint_type == "revolute" else ""
    txt = f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="foot">
    <inertial><origin xyz="0 0 0"/><mass value="{M_FOOT}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="hinge" type="{joint_type}">
    <parent link="foot"/><child link="bob"/><origin xyz="0 0 {H}"/><axis xyz="0 1 0"/>{limit}
  </joint>
  <link name="bob">
    <inertial><origin xyz="0 0 {-L}"/><mass value="{M_BOB}"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="{IYY}" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="bob"/><child link="tip"/><origin xyz="0 0 {-L}"/></joint>
  <link name="tip"/>
</robot>
"""
    p = tmp_path / f"pendulum_{joint_type}.urdf"
    p.write_text(txt)
    return p


def pendulum_mjcf(tmp_path, root="", foot_pos="0 0 0"):
    txt = f"""<mujoco model="pendulum">
  <compiler angle="radian"/>
  <worldbody>
    <body name="foot" pos="{foot_pos}" euler="0.2 -0.1 0.4">{root}
      <inertial pos="0 0 0" mass="{M_FOOT}" diaginertia="0.01 0.01 0.01"/>
      <body name="bob" pos="0 0 {H}">
        <joint name="hinge" type="hinge" axis="0 1 0" range="-2 2" limited="true"/>
        <inertial pos="0 0 {-L}" mass="{M_BOB}" diaginertia="0.02 {IYY} 0.03"/>
        <site name="tip" pos="0 0 {-L}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
    p = tmp_path / "pendulum.xml"
    p.write_text(txt)
    return p


def make_pendulum(path, planar, offset=(0.1, -0.05, 0.02)):
    return PinocchioReference(path, joint_names=["hinge"], locked={}, support_frame="foot",
                              support_offset=offset, base_frame="foot", extremities={"tip": "tip"}, planar=planar)


def check_pendulum(ref, offset):
    ox, oy, oz = offset
    m = M_FOOT + M_BOB
    rows = [0, 2, 4] if ref.planar else list(range(6))
    assert ref.nj == 1 and ref.nt == len(rows)
    assert abs(ref.mass - m) < 1e-14
    for theta, dtheta, ddtheta in [(0.3, 0.7, -0.4), (-1.1, -1.3, 2.0), (0.0, 1.0, 0.5), (1.9, 0.2, 0.0)]:
        th, dth = np.array([theta]), np.array([dtheta])
        s, c = math.sin(theta), math.cos(theta)
        rb = np.array([-L * s - ox, -oy, H - L * c - oz])  # bob CoM in S
        rf = np.array([-ox, -oy, -oz])                     # foot CoM in S
        vb = np.array([-L * c, 0.0, L * s]) * dtheta
        assert np.allclose(ref.com(th), (M_FOOT * rf + M_BOB * rb) / m, rtol=0, atol=1e-14)
        D11 = M_BOB * L**2 + IYY
        assert abs(ref.mass_matrix(th)[0, 0] - D11) < 1e-12
        assert abs(ref.gravity(th)[0] - M_BOB * ref.g0 * L * s) < 1e-12
        assert abs(ref.bias(th, dth)[0]) < 1e-12
        p = M_BOB * vb
        L_rf = np.cross(rb, p) + np.array([0.0, IYY * dtheta, 0.0])
        h = np.concatenate([p, L_rf])
        assert np.allclose(ref.momentum(th, dth), h[rows], rtol=0, atol=1e-12)
        assert np.allclose(ref.d21(th)[:, 0] * dtheta, h[rows], rtol=0, atol=1e-12)
        # dh/dt at ddtheta = 0: dp = m (L s, 0, L c) dtheta^2; dL = r x dp
        ab = np.array([L * s, 0.0, L * c]) * dtheta**2
        dh = np.concatenate([M_BOB * ab, np.cross(rb, M_BOB * ab)])
        assert np.allclose(ref.vc2(th, dth), dh[rows], rtol=0, atol=1e-12)
        rG = ref.com(th)
        g2 = np.concatenate([[0, 0, m * ref.g0], np.cross(rG, [0, 0, m * ref.g0])])
        assert np.allclose(ref.g2(th), g2[rows], rtol=0, atol=1e-12)
        # Q_RF = dh/dt + g2; its y moment is the ground torque about the support point
        # base (the foot) sits at -offset with identity orientation and does not move
        T, J = ref.base_pose(th)
        assert np.allclose(T[:3, :3], np.eye(3), atol=1e-15) and np.allclose(T[:3, 3], -np.asarray(offset), atol=1e-15)
        assert np.abs(J).max() < 1e-15
        # extremity: the tip, in the foot frame
        Te, Je, acc, joints = ref.extremity("tip", th, dth)
        assert joints == [0]
        ptip = np.array([-L * s, 0.0, H - L * c])
        Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        assert np.allclose(Te[:3, :3], Ry, atol=1e-14) and np.allclose(Te[:3, 3], ptip, atol=1e-14)
        assert np.allclose(Je[:, 0], np.array([-L * c, 0, L * s, 0, 1, 0])[rows], atol=1e-14)
        assert np.allclose(acc, np.array([L * s * dtheta**2, 0, L * c * dtheta**2, 0, 0, 0])[rows], atol=1e-13)


@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("joint_type", ["revolute", "continuous"])
def test_pendulum_closed_form_urdf(tmp_path, planar, joint_type):
    off = (0.1, -0.05, 0.02)
    ref = make_pendulum(pendulum_urdf(tmp_path, joint_type), planar, off)
    if joint_type == "continuous":
        assert ref.model.joints[ref.model.getJointId("hinge")].nq == 2
        assert np.all(np.abs(ref.joint_limits()[0]) == math.pi)
    check_pendulum(ref, off)


@pytest.mark.parametrize("root", ["", '<freejoint name="root"/>'])
@pytest.mark.parametrize("foot_pos", ["0 0 0", "0.3 -0.2 0.5"])
def test_pendulum_closed_form_mjcf(tmp_path, root, foot_pos):
    """The top body's placement in the MJCF world (and a free joint, if any) must not matter."""
    off = (0.1, -0.05, 0.02)
    ref = make_pendulum(pendulum_mjcf(tmp_path, root, foot_pos), False, off)
    check_pendulum(ref, off)
    assert np.allclose(ref.joint_limits()[1], [2.0])


def test_mjcf_planar_root_not_implemented(tmp_path):
    root = ('<joint name="rx" type="slide" axis="1 0 0"/><joint name="rz" type="slide" axis="0 0 1"/>'
            '<joint name="ry" type="hinge" axis="0 1 0"/>')
    with pytest.raises(NotImplementedError, match="planar"):
        make_pendulum(pendulum_mjcf(tmp_path, root), True)


def test_errors(tmp_path):
    path = pendulum_urdf(tmp_path)
    kw = dict(joint_names=["hinge"], locked={}, support_frame="foot", support_offset=(0, 0, 0),
              base_frame="foot", extremities={"tip": "tip"}, planar=False)
    with pytest.raises(ValueError, match="support_frame"):
        PinocchioReference(path, **{**kw, "support_frame": "nope"})
    with pytest.raises(ValueError, match="base_frame"):
        PinocchioReference(path, **{**kw, "base_frame": "nope"})
    with pytest.raises(ValueError, match="extremity"):
        PinocchioReference(path, **{**kw, "extremities": {"tip": "nope"}})
    with pytest.raises(ValueError, match="unknown joint"):
        PinocchioReference(path, **{**kw, "joint_names": ["hinge", "nope"]})
    with pytest.raises(ValueError, match="neither"):
        PinocchioReference(path, **{**kw, "joint_names": []})
    with pytest.raises(ValueError, match="unknown extremity"):
        PinocchioReference(path, **kw).extremity("nope", [0.0], [0.0])
