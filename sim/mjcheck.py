"""MuJoCo as a third, independent reference for the model terms.

:func:`mujoco_terms` evaluates, with MuJoCo's own kinematics and composite
rigid-body inertia, the terms ifpc derives symbolically: total mass, whole-body
CoM in the support frame, and the support-constrained joint-space inertia D11.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from ifpc.sim.convert import FREE_JOINT, ONE_DOF_JOINTS, matrix_to_quat
from ifpc.sim.mjmodel import compile_spec, frame_pose, load_spec

__all__ = ["mujoco_terms", "mujoco_momentum", "build_model"]


def build_model(model_path: str | os.PathLike) -> mujoco.MjModel:
    """The compiled free-root MuJoCo model used by :func:`mujoco_terms`.

    Everything that is not rigid-body inertia is switched off in the model so it
    cannot leak into ``qM``: armature, damping, friction loss, stiffness and
    gravity compensation are zeroed.
    """
    model = compile_spec(load_spec(model_path, root="free"), model_path)
    model.dof_armature[:] = 0.0
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.jnt_stiffness[:] = 0.0
    model.body_gravcomp[:] = 0.0
    return model


def _support_body_and_point(model, data, support_frame, support_offset):
    """World pose (R, p) of S and the body S is attached to."""
    R, p = frame_pose(model, data, support_frame)
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, support_frame)
    if bid < 0:
        bid = int(model.site_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, support_frame)])
    return R, p + R @ support_offset, bid


def _held(model_path, joint_names, locked, support_frame, support_offset, theta, model):
    """(model, data, M, N) with S held at the world origin: positions computed (``mj_fwdPosition``),
    M the full inertia matrix, N the (nv x n) map from theta rates to all dofs."""
    if model is None:
        model = build_model(model_path)
    joint_names = list(joint_names)
    theta = np.asarray(theta, dtype=float).reshape(-1)
    offset = np.asarray(support_offset, dtype=float).reshape(3)
    if theta.shape != (len(joint_names),):
        raise ValueError(f"theta has {theta.size} values for {len(joint_names)} joint names")
    if len(set(joint_names)) != len(joint_names):
        raise ValueError("joint_names has duplicates")
    both = set(joint_names) & set(locked)
    if both:
        raise ValueError(f"joints both in joint_names and locked: {sorted(both)}")

    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == FREE_JOINT]
    if len(free) != 1:
        raise ValueError(f"expected exactly one free joint, found {len(free)}")
    free_id = free[0]
    free_q = model.jnt_qposadr[free_id]
    free_v = model.jnt_dofadr[free_id]

    def one_dof(name):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"no joint named {name!r} in the MuJoCo model")
        if int(model.jnt_type[jid]) not in ONE_DOF_JOINTS:
            raise ValueError(f"joint {name!r} is not a hinge or slide joint")
        return jid

    theta_ids = [one_dof(n) for n in joint_names]
    locked_ids = {n: one_dof(n) for n in locked}
    listed = set(theta_ids) | set(locked_ids.values())
    missing = [model.joint(j).name for j in range(model.njnt) if j != free_id and j not in listed]
    if missing:
        raise ValueError(f"joints neither in joint_names nor locked: {missing}")

    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    for jid, value in zip(theta_ids, theta):
        qpos[model.jnt_qposadr[jid]] = value
    for name, jid in locked_ids.items():
        qpos[model.jnt_qposadr[jid]] = float(locked[name])

    # base at identity: pose of S relative to the base, T_bS = (R, p)
    qpos[free_q : free_q + 3] = 0.0
    qpos[free_q + 3 : free_q + 7] = (1.0, 0.0, 0.0, 0.0)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    R_bs, p_bs, _ = _support_body_and_point(model, data, support_frame, offset)
    # base = T_bS^-1 puts S at the origin with identity orientation
    R_base = R_bs.T
    qpos[free_q : free_q + 3] = -R_base @ p_bs
    qpos[free_q + 3 : free_q + 7] = matrix_to_quat(R_base)  # MuJoCo order: w, x, y, z
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_fwdPosition(model, data)  # kinematics, com, crb -> qM

    R_s, p_s, body = _support_body_and_point(model, data, support_frame, offset)
    pose_err = max(np.abs(R_s - np.eye(3)).max(), np.abs(p_s).max())
    if pose_err > 1e-9:
        raise RuntimeError(f"support frame not at the world origin after placing the base (error {pose_err:.3e})")

    nv = model.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)

    jacp = np.zeros((3, nv))
    jacr = np.zeros((3, nv))
    mujoco.mj_jac(model, data, jacp, jacr, p_s, body)
    J = np.vstack([jacp, jacr])
    J_b = J[:, free_v : free_v + 6]
    theta_dofs = [int(model.jnt_dofadr[j]) for j in theta_ids]
    J_theta = J[:, theta_dofs]
    N = np.zeros((nv, len(joint_names)))
    N[free_v : free_v + 6, :] = -np.linalg.solve(J_b, J_theta)
    for col, dof in enumerate(theta_dofs):
        N[dof, col] = 1.0
    return model, data, M, N


def mujoco_terms(
    model_path: str | os.PathLike,
    *,
    joint_names: Sequence[str],
    locked: Mapping[str, float],
    support_frame: str,
    support_offset,
    theta,
    model: mujoco.MjModel | None = None,
) -> dict:
    """Mass, CoM in S and D11 = N^T M N from MuJoCo.

    S is the body or site ``support_frame`` with its origin moved by
    ``support_offset`` (in that frame's axes), held fixed at the world origin
    with identity orientation.  ``theta`` are the values of ``joint_names`` (in
    that order), ``locked`` holds the values of the remaining joints; every
    non-root joint of the model must be in exactly one of the two.

    M is ``mj_fullM`` of ``qM`` with armature (and every non-inertial term)
    removed; N = [-J_b^-1 J_theta; I] maps the theta rates to all dofs, with
    J = [jacp; jacr] = ``mj_jac`` of the point S on its body, J_b its six
    free-joint columns and J_theta its theta columns; locked dofs get zero rows.

    ``model`` may pass a model from :func:`build_model` to skip recompiling
    (``model_path`` is then ignored).

    Returns ``dict(mass=float, com=ndarray(3), mass_matrix=ndarray((n, n)))``.
    """
    model, data, M, N = _held(model_path, joint_names, locked, support_frame, support_offset, theta, model)
    D11 = N.T @ M @ N
    D11 = 0.5 * (D11 + D11.T)

    mass = float(np.sum(model.body_mass))
    com = data.subtree_com[0].copy()  # whole body, world = S
    return dict(mass=mass, com=com, mass_matrix=D11)


def mujoco_momentum(
    model_path: str | os.PathLike,
    *,
    joint_names: Sequence[str],
    locked: Mapping[str, float],
    support_frame: str,
    support_offset,
    theta,
    dtheta,
    model: mujoco.MjModel | None = None,
) -> np.ndarray:
    """Momentum about the origin of S, ``h_S = (m dr_G ; r_G x m dr_G + L_G)`` (6,), from MuJoCo.

    S is held at the world origin as in :func:`mujoco_terms`; the base velocity comes
    from the constraint (``qvel = N dtheta``, so S does not move).  ``mj_subtreeVel``
    gives the CoM velocity and the angular momentum about the CoM of the root body's
    subtree (the whole robot), which are moved to S here.
    """
    model, data, _, N = _held(model_path, joint_names, locked, support_frame, support_offset, theta, model)
    dtheta = np.asarray(dtheta, dtype=float).reshape(-1)
    if dtheta.shape != (len(list(joint_names)),):
        raise ValueError(f"dtheta has {dtheta.size} values for {len(list(joint_names))} joint names")
    data.qvel[:] = N @ dtheta
    mujoco.mj_comVel(model, data)
    mujoco.mj_subtreeVel(model, data)
    root = 1  # the top body: its subtree is the whole robot
    mass = float(model.body_subtreemass[root])
    com = data.subtree_com[root]
    lin = mass * data.subtree_linvel[root]
    ang = np.cross(com, lin) + data.subtree_angmom[root]
    return np.concatenate([lin, ang])
