"""The joint torques of torque mode: eq. 13 with the desired ground wrench shared between the feet.

The generated model is rooted at the support foot RF (S fixed, eq. 11), so eq. 13 holds with the
support reaction as the constraint force it folds in: in single support the feed-forward torque is
the controller's ``TickResult.tau = D11 ddtheta_ref + vC1 + g1``.  In double support the second
foot LF also pushes on the ground; with F_LF the wrench the ground applies at LF (force; moment about
LF's sole origin, S axes) and J_LF the twist Jacobian of LF's sole frame relative to S (S axes),

    D11 ddtheta + vC1 + g1 = tau + J_LF^T F_LF        so        tau = TickResult.tau - J_LF^T F_LF,

and RF takes the rest of the desired total ground wrench Q = TickResult.wrench (eq. 15).  Any F_LF
balances the same motion (the closed chain's internal forces); :func:`share_wrench` picks one by
Kajita's ZMP distribution (Kajita et al., *Introduction to Humanoid Robotics*, 2014, ch. 3):

* p, the ZMP of Q (eq. 6), is projected on the segment from RF's sole centre c_R to LF's c_L:
  s = clip((p - c_R).(c_L - c_R) / |c_L - c_R|^2, 0, 1) (horizontal components), and
  alpha = 1 - s is RF's share: f_R = alpha f, f_L = (1 - alpha) f;
* the residual moment m = n_RF - c_R x f_R - c_L x f_L (n_RF Q's moment about RF) is split the same
  way, alpha m about c_R and (1 - alpha) m about c_L, so each foot's CoP sits at its centre moved
  by p's offset from the segment, and the two wrenches sum to Q exactly;
* each CoP is then clipped into its sole rectangle (``FootWrenches.clipped``: the sum no longer
  equals Q) and each foot's friction is checked (|f_t| <= mu f_z in its sole frame).

Planar models (nt = 3: fx, fz, ty) are embedded in 3D (rows 0, 2, 4) and projected back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifpc.conventions import Sole, as_rows, as_six, zmp_from_wrench
from ifpc.runtime.controller import Phase

__all__ = ["FootWrenches", "TorqueCommand", "share_wrench", "transport",
           "joint_torques", "torque_command"]


@dataclass(frozen=True)
class FootWrenches:
    """The desired ground wrench shared between the feet (forces on the robot, S axes, nt rows)."""

    rf: np.ndarray        # on the support foot, about RF
    lf: np.ndarray        # on the second foot, about its sole origin LF (zero in single support)
    alpha: float          # share of Q on RF, in [0, 1]
    cop_rf: np.ndarray    # (3,) RF's CoP in S (NaN when unloaded)
    cop_lf: np.ndarray    # (3,) LF's CoP in S (NaN when unloaded)
    clipped: bool         # a CoP was moved into its sole: rf + lf (moved to RF) no longer equals Q
    friction_ok: bool     # every foot has f_z >= 0 and |f_t| <= mu f_z in its sole frame


@dataclass(frozen=True)
class TorqueCommand:
    """The feed-forward joint torques of one tick (generated joint order) and the wrench sharing behind them."""

    tau: np.ndarray
    feet: FootWrenches


def _cross(a, b) -> np.ndarray:
    """a x b for 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def transport(w, from_point, to_point) -> np.ndarray:
    """The wrench ``w`` (force; moment about ``from_point``) about ``to_point``, same axes (nt = 6 or 3)."""
    w6 = as_six(w)
    m = w6[3:] + _cross(np.asarray(from_point, float) - np.asarray(to_point, float), w6[:3])
    return as_rows(np.concatenate([w6[:3], m]), np.asarray(w).shape[0])


def _foot(f, m_c, R, p, sole: Sole, mu: float):
    """One foot's share (force f, moment m_c about its sole centre, S axes) with its CoP clipped into its sole:
    (moment about the foot's sole origin p, CoP in S, clipped, friction ok)."""
    c = np.array([*sole.centre, 0.0])
    fl, ml = R.T @ f, R.T @ m_c
    if fl[2] <= 0.0:
        unloaded = not np.any(f) and not np.any(m_c)
        return m_c + _cross(R @ c, f), np.full(3, np.nan), False, unloaded
    # the CoP q in the sole plane: the moment about q, ml - (q - c) x fl, is normal to the sole (eq. 6)
    q = c + np.array([-ml[1] / fl[2], ml[0] / fl[2], 0.0])
    tau_n = ml[2] - _cross(q - c, fl)[2]
    inside = np.array([np.clip(q[0], sole.x_back, sole.x_front), np.clip(q[1], sole.y_right, sole.y_left), 0.0])
    clipped = bool(np.any(inside != q))
    # f applied at the (clipped) CoP with the same normal moment, about the sole origin
    m_o = R @ (_cross(inside, fl) + np.array([0.0, 0.0, tau_n]))
    friction = bool(np.hypot(fl[0], fl[1]) <= mu * fl[2])
    return m_o, p + R @ inside, clipped, friction


def share_wrench(Q, soles: tuple[Sole, Sole], lf_pose=None, *, mu: float = 1.0) -> FootWrenches:
    """Share the desired total ground wrench ``Q`` (about RF, S axes) between RF and LF (Kajita's ZMP
    distribution, see the module docstring); ``lf_pose`` (4x4 pose of LF's sole frame in S) None: single
    support, everything on RF. ``soles``: RF's and LF's rectangles, each in its own sole frame."""
    nt = np.asarray(Q).shape[0]
    Q6 = as_six(Q)
    f, n = Q6[:3], Q6[3:]
    T_l = np.eye(4) if lf_pose is None else np.asarray(lf_pose, dtype=float)
    R_l, p_l = T_l[:3, :3], T_l[:3, 3]
    c_r, c_l = np.array([*soles[0].centre, 0.0]), p_l + R_l @ np.array([*soles[1].centre, 0.0])
    alpha = 1.0
    if lf_pose is not None:
        p = np.append(zmp_from_wrench(Q6), 0.0) if f[2] > 0.0 else c_r
        d = (c_l - c_r)[:2]
        alpha = 1.0 - float(np.clip((p - c_r)[:2] @ d / (d @ d), 0.0, 1.0))
    f_r, f_l = alpha * f, (1.0 - alpha) * f
    m = n - _cross(c_r, f_r) - _cross(c_l, f_l)     # residual moment, split as the forces
    m_r, cop_r, clip_r, fric_r = _foot(f_r, alpha * m, np.eye(3), np.zeros(3), soles[0], mu)
    m_l, cop_l, clip_l, fric_l = _foot(f_l, (1.0 - alpha) * m, R_l, p_l, soles[1], mu)
    return FootWrenches(rf=as_rows(np.concatenate([f_r, m_r]), nt), lf=as_rows(np.concatenate([f_l, m_l]), nt),
                        alpha=alpha, cop_rf=cop_r, cop_lf=cop_l, clipped=clip_r or clip_l,
                        friction_ok=fric_r and fric_l)


def joint_torques(tau_rf, J_lf, F_lf) -> np.ndarray:
    """Eq. 13 with the second foot's contact: tau = (D11 ddtheta + vC1 + g1) - J_LF^T F_LF."""
    return np.asarray(tau_rf, dtype=float) - np.asarray(J_lf, dtype=float).T @ np.asarray(F_lf, dtype=float)


def _is_double(phase) -> bool:
    """True for Phase.DOUBLE or "double"."""
    return phase.lower() == "double" if isinstance(phase, str) else int(phase) == Phase.DOUBLE


def torque_command(res, state, model, soles: tuple[Sole, Sole], phase, *, second_foot: str = "left_foot",
                   mu: float = 1.0) -> TorqueCommand:
    """The torque-mode ``Command.tau`` of a tick: the controller's ``res`` (TickResult: tau, wrench) at the
    measured ``state`` (theta), ``res.wrench`` shared between the feet in double support (``phase``)."""
    if not _is_double(phase):
        return TorqueCommand(np.asarray(res.tau, dtype=float).copy(), share_wrench(res.wrench, soles, mu=mu))
    T_l, J_l = model.extremity_in_s(second_foot, state.theta)
    feet = share_wrench(res.wrench, soles, T_l, mu=mu)
    return TorqueCommand(joint_torques(res.tau, J_l, feet.lf), feet)
