"""Convention conversions between MuJoCo and Pinocchio (ifpc.sim.convert)."""

from __future__ import annotations


import mujoco
import numpy as np
import pytest

from ifpc.derive.config import erd_share_dir

from ifpc.sim import convert

TALOS_URDF = erd_share_dir() / "talos_data" / "robots" / "talos_reduced.urdf"


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_quat_round_trip_and_order():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = _random_quat(rng)
        assert np.array_equal(convert.quat_xyzw_to_wxyz(convert.quat_wxyz_to_xyzw(q)), q)
        assert np.array_equal(convert.quat_wxyz_to_xyzw(convert.quat_xyzw_to_wxyz(q)), q)
    assert np.array_equal(convert.quat_wxyz_to_xyzw([1.0, 2.0, 3.0, 4.0]), [2.0, 3.0, 4.0, 1.0])
    assert np.array_equal(convert.quat_xyzw_to_wxyz([2.0, 3.0, 4.0, 1.0]), [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError):
        convert.quat_wxyz_to_xyzw([1.0, 0.0, 0.0])


def test_quat_to_matrix_matches_mujoco_and_pinocchio():
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = _random_quat(rng)
        R = convert.quat_to_matrix(q)
        R_mj = np.zeros(9)
        mujoco.mju_quat2Mat(R_mj, q)
        assert np.allclose(R, R_mj.reshape(3, 3), atol=1e-14)
        x, y, z, w = convert.quat_wxyz_to_xyzw(q)
        assert np.allclose(R, pin.Quaternion(w, x, y, z).toRotationMatrix(), atol=1e-14)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-14)
        # matrix_to_quat is the inverse up to sign
        q2 = convert.matrix_to_quat(R)
        assert np.allclose(q2, q * np.sign(q[0]), atol=1e-12)
    # 90 degrees about z
    Rz = convert.quat_to_matrix([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    assert np.allclose(Rz, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    # not necessarily unit: normalised first (mju_quat2Mat expects a unit quaternion)
    assert np.allclose(convert.quat_to_matrix(3.0 * q), convert.quat_to_matrix(q), atol=1e-15)
    with pytest.raises(ValueError, match="zero"):
        convert.quat_to_matrix(np.zeros(4))


def test_one_table_of_joint_types():
    """ifpc.sim.convert holds the MuJoCo joint types; world, mjcheck and mjmodel use that table."""
    from ifpc.sim import mjcheck, mjmodel, world

    assert convert.FREE_JOINT == int(mujoco.mjtJoint.mjJNT_FREE)
    assert set(convert.ONE_DOF_JOINTS) == {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    assert world.ONE_DOF_JOINTS is mjcheck.ONE_DOF_JOINTS is convert.ONE_DOF_JOINTS
    assert world.FREE_JOINT is mjcheck.FREE_JOINT is mjmodel.FREE_JOINT is convert.FREE_JOINT


def test_spatial_round_trip():
    v = np.arange(6.0)
    assert np.array_equal(convert.spatial_rotlin_to_linang(v), [3, 4, 5, 0, 1, 2])
    assert np.array_equal(convert.spatial_linang_to_rotlin(convert.spatial_rotlin_to_linang(v)), v)
    V = np.random.default_rng(2).normal(size=(4, 6))
    assert np.array_equal(convert.spatial_rotlin_to_linang(convert.spatial_linang_to_rotlin(V)), V)


def test_free_velocity_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(10):
        qpos7 = np.concatenate([rng.normal(size=3), _random_quat(rng)])
        qvel6 = rng.normal(size=6)
        v = convert.free_velocity_mj_to_pin(qpos7, qvel6)
        assert np.allclose(convert.free_velocity_pin_to_mj(qpos7, v), qvel6, atol=1e-14)
        # angular part unchanged, linear part rotated into the body frame
        assert np.array_equal(v[3:], qvel6[3:])
        R = convert.quat_to_matrix(qpos7[3:])
        assert np.allclose(R @ v[:3], qvel6[:3], atol=1e-14)


def test_free_velocity_single_body_against_mujoco():
    """A lone free body: MuJoCo's own object velocity confirms the qvel convention."""
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body name='b'><freejoint/>"
        "<geom type='box' size='.1 .2 .3' pos='.1 -.2 .3' mass='1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    rng = np.random.default_rng(4)
    data.qpos[:3] = rng.normal(size=3)
    data.qpos[3:] = _random_quat(rng)
    data.qvel[:] = rng.normal(size=6)
    mujoco.mj_forward(model, data)
    res = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, 1, res, 1)  # local axes
    v_local = convert.spatial_rotlin_to_linang(res)
    assert np.allclose(v_local, convert.free_velocity_mj_to_pin(data.qpos, data.qvel), atol=1e-12)


@pytest.mark.reference
def test_free_flyer_velocity_talos_against_pinocchio():
    """World velocity of Talos body points: MuJoCo equals Pinocchio after the conversion."""
    pin = pytest.importorskip("pinocchio")
    from ifpc.sim.mjmodel import load_spec

    model = load_spec(TALOS_URDF, root="free").compile()
    data = mujoco.MjData(model)
    pmodel = pin.buildModelFromUrdf(str(TALOS_URDF), pin.JointModelFreeFlyer())
    pdata = pmodel.createData()
    rng = np.random.default_rng(5)
    bodies = ["right_sole_link", "left_sole_link", "arm_right_7_link", "head_2_link", "base_link"]
    for _ in range(3):
        data.qpos[:3] = rng.normal(size=3)
        data.qpos[3:7] = _random_quat(rng)
        data.qpos[7:] = rng.uniform(-1.0, 1.0, size=model.nq - 7)
        data.qvel[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)

        q = convert.qpos_to_pin(model, data.qpos, pmodel)
        v = convert.qvel_to_pin(model, data.qpos, data.qvel, pmodel)
        pin.forwardKinematics(pmodel, pdata, q, v)
        pin.updateFramePlacements(pmodel, pdata)
        for name in bodies:
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            fid = pmodel.getFrameId(name)
            # same pose
            assert np.allclose(pdata.oMf[fid].translation, data.xpos[bid], atol=1e-12)
            assert np.allclose(pdata.oMf[fid].rotation, data.xmat[bid].reshape(3, 3), atol=1e-12)
            # same world-aligned velocity of the body origin
            # (mjOBJ_XBODY: the body frame; mjOBJ_BODY would be its inertial frame)
            res = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, bid, res, 0)
            v_mj = convert.spatial_rotlin_to_linang(res)
            v_pin = pin.getFrameVelocity(pmodel, pdata, fid, pin.LOCAL_WORLD_ALIGNED).vector
            assert np.allclose(v_mj, v_pin, atol=1e-10), name
        # and by finite differences of MuJoCo positions (independent of mj_objectVelocity)
        h = 1e-7
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "arm_right_7_link")
        qpos1 = data.qpos.copy()
        mujoco.mj_integratePos(model, qpos1, data.qvel, h)
        d1 = mujoco.MjData(model)
        d1.qpos[:] = qpos1
        mujoco.mj_kinematics(model, d1)
        v_fd = (d1.xpos[bid] - data.xpos[bid]) / h
        fid = pmodel.getFrameId("arm_right_7_link")
        v_pin = pin.getFrameVelocity(pmodel, pdata, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert np.allclose(v_fd, v_pin, atol=1e-5)


def test_qpos_to_pin_unknown_joint_raises():
    pin = pytest.importorskip("pinocchio")
    pmodel = pin.Model()
    pmodel.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "missing_joint")
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='other' axis='0 1 0'/>"
        "<geom size='.1' mass='1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="missing_joint"):
        convert.qpos_to_pin(model, np.zeros(model.nq), pmodel)
