"""Independent numerical reference for the IFPC model terms, built only on Pinocchio.

Pinocchio cannot re-root a kinematic tree at the support foot, so the robot is
loaded with a FREE-FLYER root and the base velocity is eliminated with the
support-foot constraint (the support frame S is rigidly fixed to the ground):

* the free-flyer placement is chosen so that S sits at the world origin with
  identity orientation, hence every world quantity is expressed in S;
* with ``J_s = [J_b  J_theta]`` the LOCAL 6 x nv frame Jacobian of S (columns
  split into the 6 free-flyer ones and the theta ones), ``J_s v = 0`` gives
  ``v = N dtheta`` with ``N = [-J_b^-1 J_theta ; I]`` (locked joints: zero rows);
* ``d/dt (J_s v) = 0`` gives ``vdot = N ddtheta + a0`` with
  ``a0 = [-J_b^-1 (dJ_s v) ; 0]`` (``dJ_s v`` is the LOCAL spatial acceleration
  of S at zero joint acceleration, which for a frame with zero twist is also
  its classical acceleration).

Then ``D11 = N^T M N``, ``vC1 = N^T rnea_{g=0}(q, v, a0)``, ``g1 = N^T g(q)``,
``D21 = X Ag N`` with ``X`` the transport of the centroidal momentum from the
CoM to RF (the origin of S), ``vC2 = X dh_G(q, v, a0)``.

All outputs are exact up to rounding (no finite differences).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ifpc.conventions import PLANAR_ROWS

__all__ = ["PinocchioReference"]

_SUPPORT_FRAME_NAME = "__ifpc_support__"
# Limits larger than this (rad or m) are treated as "no limit" by random_state.
_ABSURD_LIMIT = 1.0e3
# Frame types by priority when a name is shared by several Pinocchio frames.
_FRAME_PRIORITY = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT)


def _skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


# ----------------------------------------------------------------------------
# model loading
# ----------------------------------------------------------------------------

def _mjcf_tree(path: Path) -> ET.Element:
    """Parse an MJCF file, inlining <include file=...> elements (recursively)."""
    root = ET.parse(path).getroot()

    def inline(elem, base_dir):
        for i, child in enumerate(list(elem)):
            if child.tag == "include":
                inc_path = Path(base_dir) / child.get("file", "")
                inc_root = ET.parse(inc_path).getroot()
                inline(inc_root, inc_path.parent)
                elem.remove(child)
                for k, sub in enumerate(list(inc_root)):
                    elem.insert(i + k, sub)
            else:
                inline(child, base_dir)

    inline(root, path.parent)
    return root


def _mjcf_root_joint_kind(path: Path) -> str:
    """'free' if the MJCF's top body has a free joint, 'none' if it has no joint.

    Raises NotImplementedError for other root joints (e.g. slide/slide/hinge planar roots).
    """
    root = _mjcf_tree(path)
    worldbodies = root.findall("worldbody")
    bodies = [b for wb in worldbodies for b in wb.findall("body")]
    if not bodies:
        raise ValueError(f"{path}: MJCF file has no body under <worldbody>")
    kinds = []
    for body in bodies:
        joints = body.findall("joint")
        free = body.findall("freejoint") + [j for j in joints if j.get("type") == "free"]
        other = [j for j in joints if j.get("type") != "free"]
        if other:
            types = [j.get("type", "hinge (default)") for j in other]
            raise NotImplementedError(
                f"{path}: top body {body.get('name')!r} has non-free root joints {types} "
                "(e.g. a slide/slide/hinge planar root); only a free joint or no root joint is supported"
            )
        kinds.append("free" if free else "none")
    if kinds.count("free") > 1:
        raise NotImplementedError(f"{path}: several top bodies with a free joint; only one floating robot is supported")
    return "free" if "free" in kinds else "none"


def _load_free_flyer_model(model_path) -> pin.Model:
    path = Path(model_path)
    if not path.is_file():
        raise ValueError(f"model file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    elif suffix == ".xml":
        if _mjcf_root_joint_kind(path) == "free":
            model = pin.buildModelFromMJCF(str(path))
        else:
            model = pin.buildModelFromMJCFAndRootJoint(str(path), pin.JointModelFreeFlyer())
    else:
        raise ValueError(f"unsupported model file extension {path.suffix!r} (expected .urdf or .xml): {path}")
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    if len(roots) != 1 or model.joints[roots[0]].shortname() != "JointModelFreeFlyer" or roots[0] != 1:
        raise NotImplementedError(
            f"{path}: expected exactly one free-flyer root joint (index 1), got "
            f"{[(model.names[j], model.joints[j].shortname()) for j in roots]}"
        )
    return model


# ----------------------------------------------------------------------------
# reference
# ----------------------------------------------------------------------------

class PinocchioReference:
    """Exact numerical reference of the IFPC model terms (see module docstring)."""

    def __init__(self, model_path, *, joint_names, locked, support_frame, support_offset, base_frame,
                 extremities, planar, g0=9.81, extremity_offsets=None):
        self.model_path = Path(model_path)
        model = _load_free_flyer_model(self.model_path)
        self.g0 = float(g0)
        self.planar = bool(planar)
        self.nt = 3 if self.planar else 6
        self._rows = list(PLANAR_ROWS) if self.planar else list(range(6))

        # ---- joints -------------------------------------------------------
        joint_names = list(joint_names)
        locked = {str(k): float(v) for k, v in dict(locked).items()}
        if len(set(joint_names)) != len(joint_names):
            raise ValueError(f"duplicate names in joint_names: {joint_names}")
        both = sorted(set(joint_names) & set(locked))
        if both:
            raise ValueError(f"joints both in joint_names and locked: {both}")
        movable = {}  # name -> joint id, every non-root joint of the model
        for j in range(2, model.njoints):
            movable[model.names[j]] = j
        for name in list(joint_names) + list(locked):
            if name not in movable:
                raise ValueError(
                    f"unknown joint {name!r} (model joints: {sorted(movable)})"
                    if name != model.names[1] else f"joint {name!r} is the free-flyer root, not a robot joint"
                )
        missing = sorted(set(movable) - set(joint_names) - set(locked))
        if missing:
            raise ValueError(f"model joints neither in joint_names nor locked: {missing}")
        self._joint_kind = {}
        for name, j in movable.items():
            jm = model.joints[j]
            if jm.nv != 1 or jm.nq not in (1, 2):
                raise NotImplementedError(
                    f"joint {name!r} of type {jm.shortname()} (nq={jm.nq}, nv={jm.nv}) is not supported; "
                    "only 1-dof joints (revolute, prismatic, continuous) are"
                )
            self._joint_kind[name] = "rub" if jm.nq == 2 else "scalar"

        self.joint_names = joint_names
        self.locked = locked
        self.nj = len(joint_names)
        self._jid = [movable[n] for n in joint_names]                  # theta i -> joint id
        self._theta_of_jid = {j: i for i, j in enumerate(self._jid)}  # joint id -> theta i
        self._iv = np.array([model.joints[j].idx_v for j in self._jid], dtype=int)

        # ---- frames -------------------------------------------------------
        self._frame_names = sorted({f.name for f in model.frames})
        s_fid = self._find_frame(model, support_frame, "support_frame")
        base_fid_model = self._find_frame(model, base_frame, "base_frame")
        ext_fid_model = {k: self._find_frame(model, v, f"extremity {k!r}") for k, v in dict(extremities).items()}
        self._s_fid = self._offset_frame(model, s_fid, support_offset, _SUPPORT_FRAME_NAME)
        for k, offset in dict(extremity_offsets or {}).items():   # the extremity point moved inside its frame
            ext_fid_model[k] = self._offset_frame(model, ext_fid_model[k], offset, f"__ifpc_extremity_{k}__")
        self._b_fid = base_fid_model
        self._e_fid = ext_fid_model
        self.support_frame, self.base_frame = support_frame, base_frame
        self.extremities = dict(extremities)

        # ---- gravity ------------------------------------------------------
        model.gravity = pin.Motion(np.array([0.0, 0.0, -self.g0]), np.zeros(3))
        self.model = model
        self.data = model.createData()
        self.model0 = model.copy()  # gravity-free copy, for the bias term
        self.model0.gravity = pin.Motion.Zero()
        self.data0 = self.model0.createData()
        self.mass = float(pin.computeTotalMass(model))

        # ---- extremity chains --------------------------------------------
        jb = model.frames[self._b_fid].parentJoint
        self._chains = {}
        for k, fid in self._e_fid.items():
            je = model.frames[fid].parentJoint
            chain = set(model.supports[je]) ^ set(model.supports[jb])
            self._chains[k] = sorted(self._theta_of_jid[j] for j in chain if j in self._theta_of_jid)

    # ------------------------------------------------------------------ utils
    @staticmethod
    def _offset_frame(model, fid, offset, name):
        """A new frame at `offset` (3,) in frame fid's axes, on the same joint; returns its id."""
        f = model.frames[fid]
        placement = f.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float).reshape(3))
        return model.addFrame(pin.Frame(name, f.parentJoint, fid, placement, pin.FrameType.OP_FRAME))

    def _find_frame(self, model, name, what):
        cands = [i for i, f in enumerate(model.frames) if f.name == name]
        if not cands:
            raise ValueError(f"unknown {what} frame {name!r} (not a Pinocchio frame of {self.model_path.name})")
        for t in _FRAME_PRIORITY:
            typed = [i for i in cands if model.frames[i].type == t]
            if len(typed) == 1:
                return typed[0]
            if len(typed) > 1:
                raise ValueError(f"ambiguous {what} frame {name!r}: {len(typed)} frames of type {t}")
        return cands[0]

    def _theta(self, theta, what="theta"):
        theta = np.asarray(theta, dtype=float).reshape(-1)
        if theta.shape != (self.nj,):
            raise ValueError(f"{what} must have {self.nj} entries, got {theta.shape}")
        return theta

    def _set_joint(self, q, jid, value):
        jm = self.model.joints[jid]
        if jm.nq == 2:
            q[jm.idx_q] = math.cos(value)
            q[jm.idx_q + 1] = math.sin(value)
        else:
            q[jm.idx_q] = value

    def configuration(self, theta):
        """Free-flyer configuration q: joints at theta / locked values, S at the world origin."""
        theta = self._theta(theta)
        model, data = self.model, self.data
        q = pin.neutral(model)
        for i, jid in enumerate(self._jid):
            self._set_joint(q, jid, theta[i])
        for name, val in self.locked.items():
            self._set_joint(q, model.getJointId(name), val)
        q[:7] = pin.SE3ToXYZQUAT(pin.SE3.Identity())
        pin.framesForwardKinematics(model, data, q)
        oMs0 = data.oMf[self._s_fid]
        P = model.jointPlacements[1]
        # oMs = P * M_ff * X with X = P^-1 oMs0; want oMs = I  =>  M_ff = P^-1 oMs0^-1 P
        M = P.inverse() * oMs0.inverse() * P
        q[:7] = pin.SE3ToXYZQUAT(M)
        pin.framesForwardKinematics(model, data, q)
        err = np.abs(data.oMf[self._s_fid].homogeneous - np.eye(4)).max()
        if err > 1e-9:  # pragma: no cover - internal consistency guard
            raise RuntimeError(f"support frame not at the world origin after re-placing the base (error {err:g})")
        return q

    def _kin(self, theta, dtheta=None):
        """q, v, a0, N and the support-frame checks; data holds FK at (q, v, a0)."""
        model, data = self.model, self.data
        q = self.configuration(theta)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        Js = pin.getFrameJacobian(model, data, self._s_fid, pin.ReferenceFrame.LOCAL)
        Jb = Js[:, :6]
        N = np.zeros((model.nv, self.nj))
        N[:6, :] = -np.linalg.solve(Jb, Js[:, self._iv])
        N[self._iv, np.arange(self.nj)] = 1.0
        if dtheta is None:
            return q, N, None, None
        dtheta = self._theta(dtheta, "dtheta")
        v = N @ dtheta
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        drift = pin.getFrameAcceleration(model, data, self._s_fid, pin.ReferenceFrame.LOCAL).vector
        a0 = np.zeros(model.nv)
        a0[:6] = -np.linalg.solve(Jb, drift)
        return q, N, v, a0

    def state(self, theta, dtheta, ddtheta=None):
        """Constraint-consistent free-flyer state (q, v, vdot, N) for (theta, dtheta, ddtheta)."""
        q, N, v, a0 = self._kin(theta, dtheta)
        a = a0 if ddtheta is None else a0 + N @ self._theta(ddtheta, "ddtheta")
        return q, v, a, N

    def _transport(self, r):
        """6x6 map from (p; L_G) to (p; L_RF = L_G + r x p)."""
        X = np.eye(6)
        X[3:, :3] = _skew(r)
        return X

    # ------------------------------------------------------------- outputs
    def com(self, theta):
        q = self.configuration(theta)
        return np.array(pin.centerOfMass(self.model, self.data, q), dtype=float).copy()

    def momentum(self, theta, dtheta):
        q, N, v, _ = self._kin(theta, dtheta)
        model, data = self.model, self.data
        pin.computeCentroidalMomentum(model, data, q, v)
        hg = data.hg.vector.copy()  # (p; L_G), world axes
        r = data.com[0].copy()
        return (self._transport(r) @ hg)[self._rows]

    def d21(self, theta):
        q, N, _, _ = self._kin(theta)
        model, data = self.model, self.data
        Ag = pin.computeCentroidalMap(model, data, q).copy()
        r = pin.centerOfMass(model, data, q).copy()
        return (self._transport(r) @ Ag @ N)[self._rows]

    def vc2(self, theta, dtheta):
        q, N, v, a0 = self._kin(theta, dtheta)
        model, data = self.model, self.data
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a0)
        dhg = data.dhg.vector.copy()
        r = data.com[0].copy()
        # d/dt (r_G x p) = r_G x dp since dr_G x p = 0
        return (self._transport(r) @ dhg)[self._rows]

    def g2(self, theta):
        r = self.com(theta)
        f = np.array([0.0, 0.0, self.mass * self.g0])
        return np.concatenate([f, np.cross(r, f)])[self._rows]

    def mass_matrix(self, theta):
        q, N, _, _ = self._kin(theta)
        M = pin.crba(self.model, self.data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        D = N.T @ M @ N
        return 0.5 * (D + D.T)

    def bias(self, theta, dtheta):
        q, N, v, a0 = self._kin(theta, dtheta)
        tau0 = pin.rnea(self.model0, self.data0, q, v, a0)
        return N.T @ tau0

    def gravity(self, theta):
        q, N, _, _ = self._kin(theta)
        g = pin.computeGeneralizedGravity(self.model, self.data, q)
        return N.T @ g

    def base_pose(self, theta):
        q, N, _, _ = self._kin(theta)
        model, data = self.model, self.data
        T = data.oMf[self._b_fid].homogeneous.copy()
        J = pin.getFrameJacobian(model, data, self._b_fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return T, (J @ N)[self._rows]

    def extremity(self, name, theta, dtheta):
        if name not in self._e_fid:
            raise ValueError(f"unknown extremity {name!r} (known: {sorted(self._e_fid)})")
        model, data = self.model, self.data
        q, N, v, a0 = self._kin(theta, dtheta)
        dtheta = self._theta(dtheta, "dtheta")
        fe, fb = self._e_fid[name], self._b_fid
        # forwardKinematics(q, v, a0) was run by _kin; Jacobians need their own passes.
        pin.forwardKinematics(model, data, q, v, a0)
        pin.computeJointJacobians(model, data, q)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        oMb, oMe = data.oMf[fb].copy(), data.oMf[fe].copy()
        bMe = oMb.inverse() * oMe
        W = pin.ReferenceFrame.WORLD
        Je, Jb = pin.getFrameJacobian(model, data, fe, W), pin.getFrameJacobian(model, data, fb, W)
        dJe = pin.getFrameJacobianTimeVariation(model, data, fe, W)
        dJb = pin.getFrameJacobianTimeVariation(model, data, fb, W)
        joints = list(self._chains[name])
        cols = self._iv[joints]
        Ad = oMb.inverse().action  # world spatial -> B spatial
        Jrel = Ad @ (Je - Jb)[:, cols]  # spatial twist of e relative to B, in B (point at B's origin)
        p = bMe.translation
        jac = Jrel.copy()
        jac[:3] -= _skew(p) @ Jrel[3:]  # velocity of e's origin: v_O + w x p
        # accelerations with ddtheta = 0 (the relative motion does not depend on the base)
        ve_w, vb_w = Je @ v, Jb @ v
        ae_w, ab_w = Je @ a0 + dJe @ v, Jb @ a0 + dJb @ v
        Vb = pin.Motion(vb_w)
        Vrel_w = pin.Motion(ve_w - vb_w)
        A = Ad @ (ae_w - ab_w - Vb.cross(Vrel_w).vector)
        Vrel = Ad @ (ve_w - vb_w)
        vO, w = Vrel[:3], Vrel[3:]
        aO, dw = A[:3], A[3:]
        acc = np.concatenate([aO + np.cross(dw, p) + np.cross(w, vO + np.cross(w, p)), dw])
        return bMe.homogeneous.copy(), jac[self._rows], acc[self._rows], joints

    def joint_limits(self):
        """(lower, upper) usable for sampling theta (see random_state)."""
        lo = np.full(self.nj, -math.pi)
        hi = np.full(self.nj, math.pi)
        model = self.model
        for i, jid in enumerate(self._jid):
            jm = model.joints[jid]
            if jm.nq != 1:
                continue
            a, b = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
            if np.isfinite(a) and np.isfinite(b) and a < b and max(abs(a), abs(b)) <= _ABSURD_LIMIT:
                lo[i], hi[i] = a, b
        return lo, hi

    def random_state(self, rng):
        lo, hi = self.joint_limits()
        theta = rng.uniform(lo, hi)
        dtheta = rng.standard_normal(self.nj)
        ddtheta = rng.standard_normal(self.nj)
        return theta, dtheta, ddtheta
