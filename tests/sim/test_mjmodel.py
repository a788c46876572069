"""Loading robot models into MuJoCo (ifpc.sim.mjmodel) and MuJoCo's model terms (ifpc.sim.mjcheck)."""

from __future__ import annotations


import mujoco
import numpy as np
import pytest

from ifpc.derive.config import erd_share_dir

from ifpc.sim.mjcheck import build_model, mujoco_terms
from ifpc.sim.mjmodel import clean_urdf, frame_pose, load_spec

TALOS_URDF = erd_share_dir() / "talos_data" / "robots" / "talos_reduced.urdf"
SUPPORT = "right_sole_link"


def _pin():
    return pytest.importorskip("pinocchio")


def _joint_names(model):
    return {model.joint(j).name for j in range(model.njnt) if int(model.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_FREE)}


# ----------------------------------------------------------------------------- mjmodel, Talos


@pytest.mark.reference
def test_talos_loads_with_each_root():
    for root, nq, nv in (("free", 39, 38), ("planar", 35, 35), ("fixed", 32, 32)):
        model = load_spec(TALOS_URDF, root=root).compile()
        assert (model.nq, model.nv) == (nq, nv), root
        # fixed-joint links stay bodies
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "right_sole_link") >= 0
        assert model.nmesh == 0  # every mesh geometry was dropped
    planar = load_spec(TALOS_URDF, root="planar").compile()
    assert [planar.joint(j).name for j in range(3)] == ["root_x", "root_z", "root_pitch"]


@pytest.mark.reference
def test_talos_urdf_cleaning():
    import xml.etree.ElementTree as ET

    robot = ET.fromstring(clean_urdf(TALOS_URDF))
    assert not list(robot.iter("visual"))
    assert not list(robot.iter("mesh"))  # visuals and mesh collisions dropped
    shapes = {child.tag for g in robot.iter("geometry") for child in g}
    assert shapes and shapes <= {"box", "cylinder", "sphere"}
    assert len(list(robot.iter("inertial"))) == len(robot.findall("link"))
    (compiler,) = robot.findall("mujoco/compiler")
    assert compiler.get("inertiafromgeom") == "false" and compiler.get("fusestatic") == "false"
    assert compiler.get("discardvisual") == "true" and compiler.get("strippath") == "false"


@pytest.mark.reference
def test_talos_mass_matches_pinocchio():
    pin = _pin()
    model = load_spec(TALOS_URDF, root="free").compile()
    pmodel = pin.buildModelFromUrdf(str(TALOS_URDF))
    m_pin = sum(inertia.mass for inertia in pmodel.inertias)
    assert abs(mujoco.mj_getTotalmass(model) - m_pin) <= 1e-9 * m_pin
    assert abs(float(np.sum(model.body_mass)) - m_pin) <= 1e-9 * m_pin


@pytest.mark.reference
def test_talos_joint_names_match_pinocchio():
    pin = _pin()
    model = load_spec(TALOS_URDF, root="free").compile()
    pmodel = pin.buildModelFromUrdf(str(TALOS_URDF))
    assert _joint_names(model) == set(pmodel.names[1:])
    assert len(_joint_names(model)) == pmodel.njoints - 1


@pytest.mark.reference
def test_frame_pose_body_and_missing():
    model = load_spec(TALOS_URDF, root="fixed").compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R, p = frame_pose(model, data, SUPPORT)
    assert R.shape == (3, 3) and p.shape == (3,)
    assert np.allclose(R @ R.T, np.eye(3))
    with pytest.raises(ValueError, match="no_such_frame"):
        frame_pose(model, data, "no_such_frame")


# ----------------------------------------------------------------------------- mjmodel, MJCF

_PENDULUM = """
<mujoco model="pendulum">
  <worldbody>
    <body name="foot" pos="0.3 -0.2 0.5">
      {root}
      <inertial pos="0 0 0" mass="{mf}" diaginertia="0.01 0.01 0.01"/>
      <site name="foot_site" pos="0 0 -0.1"/>
      <body name="link" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" armature="0.7" damping="3"/>
        <inertial pos="0 0 {l}" mass="{m}" diaginertia="{ixx} {iyy} {izz}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
_M, _L, _MF, _I = 2.5, 0.4, 1.3, (0.03, 0.05, 0.07)


def _write_pendulum(tmp_path, root=""):
    path = tmp_path / "pendulum.xml"
    path.write_text(
        _PENDULUM.format(root=root, m=_M, l=_L, mf=_MF, ixx=_I[0], iyy=_I[1], izz=_I[2])
    )
    return path


@pytest.mark.parametrize(
    "existing",
    [
        "",
        "<freejoint name='old_free'/>",
        "<joint name='px' type='slide' axis='1 0 0'/><joint name='pz' type='slide' axis='0 0 1'/>"
        "<joint name='py' type='hinge' axis='0 1 0'/>",
    ],
)
def test_mjcf_root_joints_replaced(tmp_path, existing):
    path = _write_pendulum(tmp_path, existing)
    free = load_spec(path, root="free").compile()
    assert free.njnt == 2 and int(free.jnt_type[0]) == int(mujoco.mjtJoint.mjJNT_FREE)
    assert free.joint(1).name == "hinge"
    planar = load_spec(path, root="planar").compile()
    assert [planar.joint(j).name for j in range(planar.njnt)] == ["root_x", "root_z", "root_pitch", "hinge"]
    fixed = load_spec(path, root="fixed").compile()
    assert [fixed.joint(j).name for j in range(fixed.njnt)] == ["hinge"]


def test_frame_pose_site(tmp_path):
    model = load_spec(_write_pendulum(tmp_path), root="fixed").compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R, p = frame_pose(model, data, "foot_site")
    assert np.allclose(R, np.eye(3)) and np.allclose(p, [0.3, -0.2, 0.4])


def test_bad_root_raises(tmp_path):
    with pytest.raises(ValueError, match="root"):
        load_spec(_write_pendulum(tmp_path), root="floating")


# ----------------------------------------------------------------------------- mjcheck, closed form


@pytest.mark.parametrize("frame, offset", [("foot", (0.0, 0.0, 0.0)), ("foot_site", (0.02, -0.05, 0.1))])
def test_mujoco_terms_closed_form_pendulum(tmp_path, frame, offset):
    """Foot held fixed, one hinge about y: D11 = m l^2 + I_yy; CoM from the two masses."""
    path = _write_pendulum(tmp_path)
    offset = np.asarray(offset)
    site = np.array([0.0, 0.0, -0.1]) if frame == "foot_site" else np.zeros(3)
    for th in (0.0, 0.3, -1.2, 2.5):
        terms = mujoco_terms(
            path, joint_names=["hinge"], locked={}, support_frame=frame, support_offset=offset, theta=[th]
        )
        assert terms["mass_matrix"].shape == (1, 1)
        assert terms["mass_matrix"][0, 0] == pytest.approx(_M * _L**2 + _I[1], rel=1e-12)
        link_com = np.array([_L * np.sin(th), 0.0, _L * np.cos(th)])  # in foot-body axes
        com_foot = (_M * link_com) / (_M + _MF)
        assert np.allclose(terms["com"], com_foot - site - offset, atol=1e-12)
        assert terms["mass"] == pytest.approx(_M + _MF, rel=1e-14)


def test_mujoco_terms_rejects_unlisted_joint(tmp_path):
    with pytest.raises(ValueError, match="hinge"):
        mujoco_terms(
            _write_pendulum(tmp_path), joint_names=[], locked={}, support_frame="foot",
            support_offset=np.zeros(3), theta=[],
        )


# ----------------------------------------------------------------------------- mjcheck vs Pinocchio, Talos


def _pinocchio_terms(pin, pmodel, pdata, joint_names, locked, support_frame, support_offset, theta):
    """Independent reference: free-flyer Pinocchio model, same definitions."""
    q = pin.neutral(pmodel)

    def idx_q(name):
        return pmodel.joints[pmodel.getJointId(name)].idx_q

    for name, value in zip(joint_names, theta):
        q[idx_q(name)] = value
    for name, value in locked.items():
        q[idx_q(name)] = value
    q[:7] = [0, 0, 0, 0, 0, 0, 1]  # base at identity (xyzw)
    fid = pmodel.getFrameId(support_frame)
    pin.framesForwardKinematics(pmodel, pdata, q)
    T_bs = pdata.oMf[fid] * pin.SE3(np.eye(3), np.asarray(support_offset, dtype=float))
    T_base = T_bs.inverse()
    q[:3] = T_base.translation
    q[3:7] = pin.Quaternion(T_base.rotation).coeffs()  # x, y, z, w
    pin.framesForwardKinematics(pmodel, pdata, q)
    T_s = pdata.oMf[fid] * pin.SE3(np.eye(3), np.asarray(support_offset, dtype=float))
    assert np.allclose(T_s.homogeneous, np.eye(4), atol=1e-12)

    M = pin.crba(pmodel, pdata, q)
    M = np.triu(M) + np.triu(M, 1).T
    pin.computeJointJacobians(pmodel, pdata, q)
    J = pin.getFrameJacobian(pmodel, pdata, fid, pin.LOCAL)
    cols = [pmodel.joints[pmodel.getJointId(n)].idx_v for n in joint_names]
    N = np.zeros((pmodel.nv, len(joint_names)))
    N[:6] = -np.linalg.solve(J[:, :6], J[:, cols])
    for c, dof in enumerate(cols):
        N[dof, c] = 1.0
    D11 = N.T @ M @ N
    com = pin.centerOfMass(pmodel, pdata, q)
    mass = sum(inertia.mass for inertia in pmodel.inertias)
    return mass, com, D11


@pytest.mark.reference
def test_mujoco_terms_talos_against_pinocchio():
    pin = _pin()
    pmodel = pin.buildModelFromUrdf(str(TALOS_URDF), pin.JointModelFreeFlyer())
    pdata = pmodel.createData()
    model = build_model(TALOS_URDF)
    all_joints = sorted(_joint_names(model))
    # support leg first, then the rest of legs and torso; arms, grippers, head locked
    joint_names = [f"leg_right_{i}_joint" for i in range(6, 0, -1)] + [
        f"leg_left_{i}_joint" for i in range(1, 7)
    ] + ["torso_1_joint", "torso_2_joint"]
    locked_names = [n for n in all_joints if n not in joint_names]
    rng = np.random.default_rng(7)
    worst = dict(mass=0.0, com=0.0, D11=0.0)
    for _ in range(5):
        theta = rng.uniform(-0.8, 0.8, size=len(joint_names))
        locked = {n: float(rng.uniform(-0.8, 0.8)) for n in locked_names}
        offset = rng.uniform(-0.1, 0.1, size=3)
        terms = mujoco_terms(
            TALOS_URDF, joint_names=joint_names, locked=locked, support_frame=SUPPORT,
            support_offset=offset, theta=theta, model=model,
        )
        mass, com, D11 = _pinocchio_terms(pin, pmodel, pdata, joint_names, locked, SUPPORT, offset, theta)
        D = terms["mass_matrix"]
        assert D.shape == (len(joint_names),) * 2
        assert np.allclose(D, D.T, atol=0.0)
        worst["mass"] = max(worst["mass"], abs(terms["mass"] - mass) / mass)
        worst["com"] = max(worst["com"], np.linalg.norm(terms["com"] - com) / np.linalg.norm(com))
        worst["D11"] = max(worst["D11"], np.linalg.norm(D - D11) / np.linalg.norm(D11))
    print("relative errors MuJoCo vs Pinocchio:", worst)
    assert worst["mass"] <= 1e-9
    assert worst["com"] <= 1e-9
    assert worst["D11"] <= 1e-9


@pytest.mark.reference
def test_mujoco_terms_ignores_armature_and_damping():
    """build_model zeroes armature and damping, and damping does not enter M anyway."""
    model = build_model(TALOS_URDF)
    assert np.all(model.dof_armature == 0.0) and np.all(model.dof_damping == 0.0)
    names = sorted(_joint_names(model))
    legs = [n for n in names if n.startswith("leg_")]
    locked = {n: 0.1 for n in names if n not in legs}
    theta = np.linspace(-0.5, 0.5, len(legs))
    kw = dict(joint_names=legs, locked=locked, support_frame=SUPPORT, support_offset=np.zeros(3), theta=theta)
    base = mujoco_terms(TALOS_URDF, model=model, **kw)["mass_matrix"]
    model.dof_damping[:] = 10.0  # damping never enters M
    assert np.array_equal(mujoco_terms(TALOS_URDF, model=model, **kw)["mass_matrix"], base)
    fresh = mujoco_terms(TALOS_URDF, **kw)["mass_matrix"]  # compiled from the file again
    assert np.allclose(fresh, base, rtol=0, atol=1e-14)
