"""Convention conversions between MuJoCo and Pinocchio / ifpc (the one tested place).

* Quaternions: MuJoCo stores ``(w, x, y, z)``, Pinocchio ``(x, y, z, w)``.
* Free joint velocity: MuJoCo's ``qvel[0:3]`` is the linear velocity of the
  body origin in WORLD axes, ``qvel[3:6]`` the angular velocity in the body's
  LOCAL axes.  Pinocchio's free-flyer velocity is ``(linear, angular)`` of the
  body origin, both in the LOCAL frame.
* Spatial vectors: MuJoCo's ``cvel``/``cfrc_*``/``mj_objectVelocity`` are
  ``(rotational, linear)``; ifpc and Pinocchio use ``(linear, angular)``.
  (Only the component order is converted here; a change of reference point
  is the caller's business.)
"""

from __future__ import annotations

import mujoco
import numpy as np

# MuJoCo joint types as plain ints (numpy's int == pybind enum works, enum == numpy int does not):
# the one table of them in ifpc.sim (world, mjcheck and mjmodel import it from here)
FREE_JOINT = int(mujoco.mjtJoint.mjJNT_FREE)
"""``mjJNT_FREE``: the 7-qpos / 6-dof root joint."""
ONE_DOF_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
"""``mjJNT_HINGE``, ``mjJNT_SLIDE``: the joint types a theta (or locked) joint may have."""

__all__ = [
    "FREE_JOINT",
    "ONE_DOF_JOINTS",
    "quat_wxyz_to_xyzw",
    "quat_xyzw_to_wxyz",
    "quat_to_matrix",
    "matrix_to_quat",
    "free_velocity_mj_to_pin",
    "free_velocity_pin_to_mj",
    "spatial_rotlin_to_linang",
    "spatial_linang_to_rotlin",
    "qpos_to_pin",
    "qvel_to_pin",
]


def quat_wxyz_to_xyzw(q) -> np.ndarray:
    """MuJoCo ``(w, x, y, z)`` to Pinocchio ``(x, y, z, w)``."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion must have shape (4,), got {q.shape}")
    return np.array([q[1], q[2], q[3], q[0]])


def quat_xyzw_to_wxyz(q) -> np.ndarray:
    """Pinocchio ``(x, y, z, w)`` to MuJoCo ``(w, x, y, z)``."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion must have shape (4,), got {q.shape}")
    return np.array([q[3], q[0], q[1], q[2]])


def quat_to_matrix(q_wxyz) -> np.ndarray:
    """Rotation matrix of a (not necessarily unit) ``(w, x, y, z)`` quaternion (MuJoCo's ``mju_quat2Mat``)."""
    q = np.asarray(q_wxyz, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion must have shape (4,), got {q.shape}")
    n = np.linalg.norm(q)
    if n == 0.0:
        raise ValueError("zero quaternion")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q / n)  # MuJoCo's own conversion (it expects a unit quaternion)
    return R.reshape(3, 3)


def matrix_to_quat(R) -> np.ndarray:
    """``(w, x, y, z)`` unit quaternion (w >= 0) of a rotation matrix (MuJoCo's mju_mat2Quat)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"rotation matrix must have shape (3, 3), got {R.shape}")
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    if q[0] < 0:
        q = -q
    return q


def _free_parts(qpos7, v6):
    qpos7 = np.asarray(qpos7, dtype=float)
    v6 = np.asarray(v6, dtype=float)
    if qpos7.shape != (7,) or v6.shape != (6,):
        raise ValueError(f"expected qpos of shape (7,) and velocity of shape (6,), got {qpos7.shape}, {v6.shape}")
    return quat_to_matrix(qpos7[3:7]), v6


def free_velocity_mj_to_pin(qpos7, qvel6) -> np.ndarray:
    """MuJoCo free-joint ``qvel`` (lin world, ang local) to Pinocchio ``v`` (lin local, ang local).

    ``qpos7`` is the MuJoCo free-joint ``qpos`` ``(x, y, z, qw, qx, qy, qz)``.
    """
    R, v = _free_parts(qpos7, qvel6)
    return np.concatenate([R.T @ v[:3], v[3:]])


def free_velocity_pin_to_mj(qpos7, v6) -> np.ndarray:
    """Pinocchio free-flyer ``v`` (lin local, ang local) to MuJoCo ``qvel`` (lin world, ang local).

    ``qpos7`` is the MuJoCo free-joint ``qpos`` ``(x, y, z, qw, qx, qy, qz)``.
    """
    R, v = _free_parts(qpos7, v6)
    return np.concatenate([R @ v[:3], v[3:]])


def spatial_rotlin_to_linang(v6) -> np.ndarray:
    """MuJoCo ``(rot, lin)`` spatial vector to ``(lin, ang)``."""
    v = np.asarray(v6, dtype=float)
    if v.shape[-1] != 6:
        raise ValueError(f"spatial vector must have 6 components, got shape {v.shape}")
    return np.concatenate([v[..., 3:], v[..., :3]], axis=-1)


def spatial_linang_to_rotlin(v6) -> np.ndarray:
    """``(lin, ang)`` spatial vector to MuJoCo ``(rot, lin)``."""
    v = np.asarray(v6, dtype=float)
    if v.shape[-1] != 6:
        raise ValueError(f"spatial vector must have 6 components, got shape {v.shape}")
    return np.concatenate([v[..., 3:], v[..., :3]], axis=-1)


def qpos_to_pin(model_mj: mujoco.MjModel, qpos, pin_model) -> np.ndarray:
    """Pinocchio configuration holding the MuJoCo joint values ``qpos``, mapped by joint name.

    A Pinocchio free-flyer joint takes the MuJoCo free joint of the same name,
    or, failing that, the model's only free joint (position copied, quaternion
    reordered wxyz -> xyzw).  One-dof joints (revolute, prismatic, and their
    unaligned variants) take the MuJoCo hinge/slide of the same name;
    unbounded revolute joints (nq = 2) take ``(cos, sin)`` of it.  A Pinocchio
    joint with no MuJoCo counterpart raises ``ValueError``.
    """
    qpos = np.asarray(qpos, dtype=float)
    if qpos.shape != (model_mj.nq,):
        raise ValueError(f"qpos must have shape ({model_mj.nq},), got {qpos.shape}")
    free_ids = [j for j in range(model_mj.njnt) if int(model_mj.jnt_type[j]) == FREE_JOINT]
    q = np.zeros(pin_model.nq)
    for jid in range(1, pin_model.njoints):
        name = pin_model.names[jid]
        jm = pin_model.joints[jid]
        idx, nq = jm.idx_q, jm.nq
        mj_id = mujoco.mj_name2id(model_mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        shortname = jm.shortname()
        if shortname == "JointModelFreeFlyer":
            if mj_id < 0 or int(model_mj.jnt_type[mj_id]) != FREE_JOINT:
                if len(free_ids) != 1:
                    raise ValueError(
                        f"Pinocchio free flyer {name!r}: no MuJoCo free joint of that name and "
                        f"{len(free_ids)} free joints in the MuJoCo model"
                    )
                mj_id = free_ids[0]
            a = model_mj.jnt_qposadr[mj_id]
            q[idx : idx + 3] = qpos[a : a + 3]
            q[idx + 3 : idx + 7] = quat_wxyz_to_xyzw(qpos[a + 3 : a + 7])
            continue
        if mj_id < 0:
            raise ValueError(f"Pinocchio joint {name!r} has no MuJoCo joint of that name")
        if int(model_mj.jnt_type[mj_id]) not in ONE_DOF_JOINTS:
            raise ValueError(f"joint {name!r}: MuJoCo type {int(model_mj.jnt_type[mj_id])} not mapped to {shortname}")
        value = qpos[model_mj.jnt_qposadr[mj_id]]
        if nq == 1:
            q[idx] = value
        elif nq == 2 and jm.nv == 1:  # unbounded revolute: (cos, sin)
            q[idx : idx + 2] = (np.cos(value), np.sin(value))
        else:
            raise ValueError(f"joint {name!r}: Pinocchio {shortname} (nq={nq}) is not mapped")
    return q


def qvel_to_pin(model_mj: mujoco.MjModel, qpos, qvel, pin_model) -> np.ndarray:
    """Pinocchio velocity holding the MuJoCo ``qvel``, mapped by joint name like :func:`qpos_to_pin`.

    The free-flyer part goes through :func:`free_velocity_mj_to_pin` (``qpos``
    gives the base orientation).
    """
    qpos = np.asarray(qpos, dtype=float)
    qvel = np.asarray(qvel, dtype=float)
    if qpos.shape != (model_mj.nq,) or qvel.shape != (model_mj.nv,):
        raise ValueError(f"qpos/qvel must have shapes ({model_mj.nq},), ({model_mj.nv},)")
    free_ids = [j for j in range(model_mj.njnt) if int(model_mj.jnt_type[j]) == FREE_JOINT]
    v = np.zeros(pin_model.nv)
    for jid in range(1, pin_model.njoints):
        name = pin_model.names[jid]
        jm = pin_model.joints[jid]
        mj_id = mujoco.mj_name2id(model_mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jm.shortname() == "JointModelFreeFlyer":
            if mj_id < 0 or int(model_mj.jnt_type[mj_id]) != FREE_JOINT:
                if len(free_ids) != 1:
                    raise ValueError(f"Pinocchio free flyer {name!r}: no unique MuJoCo free joint")
                mj_id = free_ids[0]
            a, d = model_mj.jnt_qposadr[mj_id], model_mj.jnt_dofadr[mj_id]
            v[jm.idx_v : jm.idx_v + 6] = free_velocity_mj_to_pin(qpos[a : a + 7], qvel[d : d + 6])
            continue
        if mj_id < 0:
            raise ValueError(f"Pinocchio joint {name!r} has no MuJoCo joint of that name")
        if jm.nv != 1 or int(model_mj.jnt_type[mj_id]) not in ONE_DOF_JOINTS:
            raise ValueError(f"joint {name!r}: {jm.shortname()} is not mapped")
        v[jm.idx_v] = qvel[model_mj.jnt_dofadr[mj_id]]
    return v
