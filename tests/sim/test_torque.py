"""Torque mode (ifpc.sim.torque, WorldOptions(mode="torque"), Command.tau): the wrench sharing between the feet,
the second foot's Jacobian and the joint torques against MuJoCo's statics, the torque-mode actuators and effort
limits, and a closed-loop double-support stand on Talos."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ifpc import bundled
from ifpc.conventions import G0, Sole
from ifpc.derive.config import load_config
from ifpc.runtime import load
from ifpc.runtime.controller import Controller, Phase
from ifpc.sim.harness import Command, Harness
from ifpc.sim.mjcheck import build_model
from ifpc.sim.mjmodel import frame_pose
from ifpc.sim.torque import joint_torques, share_wrench, torque_command, transport
from ifpc.sim.world import WorldOptions, build_world

pytestmark = pytest.mark.sim

FEET = ("right_sole_link", "left_sole_link")
SOLE_R = Sole(x_front=0.105, x_back=-0.105, y_left=0.065, y_right=-0.065)
SOLE_L = SOLE_R  # Talos' sole rectangle is symmetric: mirrored in y it is the same


@pytest.fixture(scope="module")
def talos():
    config = load_config(bundled.config_path("talos"))
    model = load("talos")
    theta0 = np.array(model.manifest.robot.posture, dtype=float)
    return config, model, theta0


@pytest.fixture(scope="module")
def torque_world(talos):
    config, model, theta0 = talos
    return build_world(config, model.joint_names, options=WorldOptions(feet=FEET, mode="torque"), posture=theta0)


# ----------------------------------------------------------------------------- wrench sharing


def _pose(yaw, p):
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = p
    return T


def _wrench_at(f, point):
    """The ground wrench about RF of a force f applied at a point (no free moment)."""
    f = np.asarray(f, float)
    return np.concatenate([f, np.cross(np.asarray(point, float), f)])


def _local_cop(w, T):
    """The CoP of a foot wrench (about the foot's sole origin, S axes) in the foot's sole frame."""
    R = T[:3, :3]
    f, m = R.T @ w[:3], R.T @ w[3:]
    return np.array([-m[1] / f[2], m[0] / f[2]])


def _inside(cop, sole, tol=1e-12):
    return sole.x_back - tol <= cop[0] <= sole.x_front + tol and sole.y_right - tol <= cop[1] <= sole.y_left + tol


LF = _pose(0.1, [0.02, 0.19, 0.0003])


@pytest.mark.parametrize("seed", range(5))
def test_shares_sum_to_q_with_each_cop_inside_its_sole(seed):
    rng = np.random.default_rng(seed)
    # a ZMP near the segment between the sole centres, a tilted force and a free moment about z
    c_l = LF[:3, 3]
    point = rng.uniform(0.2, 0.8) * c_l + rng.uniform(-0.02, 0.02, 3) * [1, 1, 0]
    point[2] = 0.0
    Q = _wrench_at([rng.uniform(-60, 60), rng.uniform(-60, 60), 900.0], point) + [0, 0, 0, 0, 0, rng.uniform(-5, 5)]
    fw = share_wrench(Q, (SOLE_R, SOLE_L), LF, mu=1.0)
    assert not fw.clipped and fw.friction_ok and 0.0 < fw.alpha < 1.0
    assert np.allclose(fw.rf + transport(fw.lf, LF[:3, 3], np.zeros(3)), Q, rtol=0, atol=1e-12 * np.abs(Q).max())
    assert np.allclose(fw.rf[:3], fw.alpha * Q[:3]) and np.allclose(fw.lf[:3], (1 - fw.alpha) * Q[:3])
    assert _inside(_local_cop(fw.rf, np.eye(4)), SOLE_R) and _inside(_local_cop(fw.lf, LF), SOLE_L)
    assert np.allclose(_local_cop(fw.lf, LF), (LF[:3, :3].T @ (fw.cop_lf - LF[:3, 3]))[:2], atol=1e-12)


def test_zmp_on_a_sole_centre_puts_all_the_load_on_that_foot():
    Q_r = _wrench_at([10.0, -5.0, 800.0], [0.0, 0.0, 0.0])
    fw = share_wrench(Q_r, (SOLE_R, SOLE_L), LF)
    assert fw.alpha == 1.0 and not np.any(fw.lf) and np.allclose(fw.rf, Q_r, atol=1e-12)
    Q_l = _wrench_at([10.0, -5.0, 800.0], LF[:3, 3] * [1, 1, 0])
    fw = share_wrench(Q_l, (SOLE_R, SOLE_L), LF)
    assert fw.alpha == pytest.approx(0.0, abs=1e-15) and np.abs(fw.rf).max() < 1e-12
    assert np.allclose(transport(fw.lf, LF[:3, 3], np.zeros(3)), Q_l, atol=1e-10)
    assert np.allclose(_local_cop(fw.lf, LF), [0.0, 0.0], atol=1e-5)  # the LF sole's 0.3 mm height: z fx / fz


def test_symmetric_stance_is_fifty_fifty():
    T = _pose(0.0, [0.0, 0.2, 0.0])
    Q = _wrench_at([0.0, 0.0, 900.0], [0.0, 0.1, 0.0])
    fw = share_wrench(Q, (SOLE_R, SOLE_L), T)
    assert fw.alpha == pytest.approx(0.5, abs=1e-15)
    assert np.allclose(fw.rf, [0, 0, 450, 0, 0, 0], atol=1e-12) and np.allclose(fw.lf, [0, 0, 450, 0, 0, 0], atol=1e-12)


def test_cop_outside_the_sole_is_clipped_and_friction_checked():
    # ZMP 15 cm ahead of the segment: each CoP would be 15 cm ahead of its sole centre (soles end at 10.5 cm)
    T = _pose(0.0, [0.0, 0.2, 0.0])
    fw = share_wrench(_wrench_at([0.0, 0.0, 900.0], [0.15, 0.1, 0.0]), (SOLE_R, SOLE_L), T)
    assert fw.clipped
    assert fw.cop_rf[0] == pytest.approx(SOLE_R.x_front) and fw.cop_lf[0] == pytest.approx(SOLE_L.x_front)
    fw = share_wrench(_wrench_at([600.0, 0.0, 900.0], [0.0, 0.1, 0.0]), (SOLE_R, SOLE_L), T, mu=0.5)
    assert not fw.clipped and not fw.friction_ok


def test_single_support_puts_everything_on_rf_and_planar_rows_work():
    Q = _wrench_at([3.0, 1.0, 700.0], [0.02, -0.01, 0.0])
    fw = share_wrench(Q, (SOLE_R, SOLE_L))
    assert fw.alpha == 1.0 and np.allclose(fw.rf, Q, atol=1e-12) and not np.any(fw.lf)
    Qp = Q[[0, 2, 4]]
    fw = share_wrench(Qp, (SOLE_R, SOLE_L), _pose(0.0, [0.1, 0.0, 0.0]))
    assert fw.rf.shape == (3,) and np.allclose(fw.rf + transport(fw.lf, [0.1, 0.0, 0.0], np.zeros(3)), Qp, atol=1e-12)


# ----------------------------------------------------------------------------- against MuJoCo


def _held(config, model, theta):
    """The free-root MuJoCo model (no armature, damping) with S at the world origin, at rest, forward computed."""
    m = build_model(config.model_path)
    d = mujoco.MjData(m)
    q = m.qpos0.copy()
    for name, v in [*zip(model.joint_names, theta), *config.locked.items()]:
        q[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    q[3:7] = (1.0, 0.0, 0.0, 0.0)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    R, p = frame_pose(m, d, config.support_frame)   # S in the root frame (no support offset for Talos)
    q[:3] = -R.T @ p
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.T.reshape(-1).copy())
    q[3:7] = quat
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    R, p = frame_pose(m, d, config.support_frame)
    assert np.abs(R - np.eye(3)).max() < 1e-12 and np.abs(p).max() < 1e-12
    return m, d


def _jac(m, d, frame):
    """[jacp; jacr] (6 x nv) of a body origin, world axes."""
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, frame)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr, d.xpos[b], b)
    return np.vstack([jp, jr])


def test_extremity_in_s_is_mujocos(talos):
    """J_LF against MuJoCo's Jacobian of left_sole_link with S held: J_L N, N = [-J_R,base^-1 J_R,theta ; I]."""
    config, model, theta0 = talos
    m, d = _held(config, model, theta0)
    J_r, J_l = _jac(m, d, FEET[0]), _jac(m, d, FEET[1])
    dofs = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in model.joint_names]
    N = np.zeros((m.nv, model.nj))
    N[:6] = -np.linalg.solve(J_r[:, :6], J_r[:, dofs])
    N[dofs, np.arange(model.nj)] = 1.0
    T, J = model.extremity_in_s("left_foot", theta0)
    R, p = frame_pose(m, d, FEET[1])
    assert np.abs(T[:3, :3] - R).max() < 1e-12 and np.abs(T[:3, 3] - p).max() < 1e-12
    assert np.abs(J - J_l @ N).max() < 1e-12


@pytest.mark.parametrize("which", ["shared", "arbitrary"])
def test_static_double_support_torques_are_mujocos(talos, which):
    """tau = g1 - J_LF^T F_LF (zero acceleration) against MuJoCo's statics of the free-floating robot:
    qfrc_bias = qfrc_actuator + J_R^T F_R + J_L^T F_L, F_R from the base rows, tau from the joint rows."""
    config, model, theta0 = talos
    m, d = _held(config, model, theta0)
    T, J = model.extremity_in_s("left_foot", theta0)
    Q = model.g2(theta0)  # static: the ground wrench balances gravity (eq. 15)
    F_l = (share_wrench(Q, (config.sole, SOLE_L), T).lf if which == "shared"
           else np.array([12.0, -30.0, 350.0, 4.0, -7.0, 1.5]))
    J_r, J_l = _jac(m, d, FEET[0]), _jac(m, d, FEET[1])
    bias = d.qfrc_bias.copy()  # gravity only at rest
    F_r = np.linalg.solve(J_r[:, :6].T, bias[:6] - J_l[:, :6].T @ F_l)
    assert np.allclose(F_r, Q - transport(F_l, T[:3, 3], np.zeros(3)), rtol=0, atol=1e-10 * np.abs(Q).max())
    dofs = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in model.joint_names]
    tau_mj = (bias - J_r.T @ F_r - J_l.T @ F_l)[dofs]
    tau = joint_torques(model.gravity(theta0), J, F_l)
    assert np.linalg.norm(tau - tau_mj) <= 1e-8 * np.linalg.norm(tau_mj)


# ----------------------------------------------------------------------------- world and harness


def _urdf_efforts(path) -> dict:
    return {j.get("name"): float(j.find("limit").get("effort")) for j in ET.parse(path).getroot().iter("joint")
            if j.find("limit") is not None and j.find("limit").get("effort") is not None}


def test_torque_world_actuators_gains_and_effort_limits(talos, torque_world):
    config, model, theta0 = talos
    w = torque_world
    m = w.model
    assert w.mode == "torque" and m.nu == 2 * w.nj + len(config.locked) and w.motor_act.shape == (w.nj,)
    assert all(m.actuator(int(a)).name == f"motor_{n}" for a, n in zip(w.motor_act, w.joint_names))
    assert np.all(m.actuator_gainprm[w.motor_act, 0] == 1.0) and not np.any(m.actuator_biasprm[w.motor_act])
    # the low-gain PD: kp = I w^2, kv = 2 zeta I w, I = max(D11_ii, min_inertia) + armature, w = 2 pi 3 Hz
    servo = w.options.servo
    I = np.maximum(np.diag(model.mass_matrix(theta0)), servo.min_inertia) + w.armature
    om = 2 * math.pi * servo.torque_bandwidth_hz
    assert np.allclose(w.kp, I * om**2, rtol=1e-8)
    assert np.allclose(w.kv, 2 * servo.torque_damping_ratio * I * om, rtol=1e-8)
    # the effort limits are the URDF's, in generated joint order
    eff = _urdf_efforts(config.model_path)
    assert np.array_equal(w.effort, [[-eff[n], eff[n]] for n in w.joint_names])
    # MuJoCo clamps motor + PD on the joint to the limit, in C
    w.place(theta0)
    d = w.data
    d.ctrl[w.motor_act] = 3.0 * w.effort[:, 1]
    mujoco.mj_forward(m, d)
    assert np.allclose(d.qfrc_actuator[w.theta_dadr], w.effort[:, 1], rtol=0, atol=1e-9)


def test_angle_world_has_no_motors(talos):
    config, model, theta0 = talos
    w = build_world(config, model.joint_names, options=WorldOptions(feet=FEET), posture=theta0)
    assert w.mode == "angle" and w.model.nu == w.nj + len(config.locked) and w.motor_act.size == 0
    with pytest.raises(ValueError, match="mode must be"):
        build_world(config, model.joint_names, options=WorldOptions(feet=FEET, mode="current"), posture=theta0)


def test_harness_counts_saturation_and_needs_tau(talos, torque_world):
    config, model, theta0 = talos
    w = torque_world
    j = w.joint_names.index("leg_right_4_joint")
    h = Harness(w, control_dt=0.005)
    h.reset(theta0)
    with pytest.raises(ValueError, match="no tau"):
        h.run(lambda t, s: Command(theta0), 0.005)
    h.reset(theta0)
    T, J = model.extremity_in_s("left_foot", theta0)
    tau = joint_torques(model.gravity(theta0), J, share_wrench(model.g2(theta0), (SOLE_R, SOLE_L), T).lf)
    tau[j] = 2.0 * w.effort[j, 1]
    log = h.run(lambda t, s: Command(theta0, np.zeros(w.nj), tau=tau), 0.005)
    assert log["tau_sat"][0] == 1 and log["tau_max_ratio"][0] == pytest.approx(2.0, rel=1e-12)
    assert log.meta["tau_sat_ticks"] == np.count_nonzero(log["tau_sat"]) >= 1
    assert log.meta["tau_sat_joint_ticks"] == np.sum(log["tau_sat"])


def test_double_support_stand_in_torque_mode(talos, torque_world):
    """3 s of closed-loop torque mode: the controller holding its initial references in double support,
    Command.tau from torque_command; the robot stands, the feet carry the weight as commanded."""
    config, model, theta0 = talos
    w = torque_world
    h = Harness(w, control_dt=0.005)
    h.reset(theta0)
    ctrl = Controller(model.folder, 0.005)
    ctrl.reset(theta0, np.zeros(model.nj))
    ref = ctrl.hold_reference()
    soles = (w.feet[0].sole, w.feet[1].sole)
    status = set()

    def policy(t, s):
        st = s.state
        res = ctrl.tick(st.theta, st.dtheta, ref, base_pose=st.base_pose, phase=Phase.DOUBLE)
        status.add(res.status.name)
        tc = torque_command(res, st, model, soles, Phase.DOUBLE, mu=w.options.mu)
        return Command(res.theta_ref, res.dtheta_ref, tau=tc.tau,
                       row={"fz_lf_cmd": tc.feet.lf[2], "clipped": int(tc.feet.clipped)})

    log = h.run(policy, 3.0)
    assert not log.meta["fell"] and log.meta["ticks"] == 601 and status == {"OK"}
    assert log.meta["tau_sat_ticks"] == 0 and np.max(log["clipped"]) == 0
    k = log["t"] >= 0.5  # after the left sole (placed 0.3 mm above the floor) has landed
    weight = w.mass * G0
    fz = log["fz_support"][k] + log["fz_foot1"][k]
    assert np.max(np.abs(fz / weight - 1.0)) < 0.03
    assert np.max(np.abs(log["fz_foot1"][k] - log["fz_lf_cmd"][k])) < 0.03 * weight
    assert np.max(np.abs(log["com_x"] - log["com_x"][0])) < 2e-3 and np.max(log["foot_slip"]) < 1e-3
