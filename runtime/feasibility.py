"""Is a reference motion physically possible? The contact conditions of paper section 2.2.

For the desired ground wrench Q_RF_ref = (f ; tau) about RF (eq. 2) at every sampled time:

* ZMP in the support polygon (eq. 6-8): margin = signed distance (m) from the desired ZMP to
  the polygon's boundary, positive inside. Single support: the right sole rectangle. Double
  support: the convex hull of both soles (the left sole placed by the scenario, from the
  model's left_foot pose composed with base_pose). A planar model checks x only, against
  [x_back, x_front].
* unilateral contact (eq. 9): margin = f_z (N), must be >= 0.
* friction (eq. 10, Coulomb): margin = mu f_z - |f_t| (N), f_t = (f_x, f_y) (f_x planar).

In double support these are conditions on the total wrench: necessary for some split of it
between the feet, not a split itself.

    report = check_motion(scenario("paper"), mu=1.0)      # scenario: ifpc.runtime.planning
    report.feasible, report.worst()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifpc.conventions import PLANAR_ROWS, convex_hull, polygon_margin, so3_log, zmp_from_wrench

from .references import Scenario

TOL = 1e-9


def support_polygon(sc: Scenario, phase: str) -> np.ndarray:
    """The support polygon in S (K, 2), CCW: the right sole, or the hull of both soles."""
    right = sc.sole.corners()
    if phase == "single":
        return right
    if phase != "double" or sc.second_sole is None:
        raise ValueError(f"{sc.name}: no support polygon for phase '{phase}'")
    pose, sole = sc.second_sole
    return convex_hull(np.vstack([right, sole.corners(pose[:3, :3], pose[:3, 3])]))


@dataclass(frozen=True)
class Report:
    """Margins over time (each (N,)); feasible when every margin is >= -TOL."""

    name: str
    mu: float
    t: np.ndarray
    phase: np.ndarray          # str per sample
    zmp: np.ndarray            # (N, 2) desired ZMP (x, y) in S, m
    zmp_margin: np.ndarray     # m, signed distance to the support polygon edge, + inside
    fz: np.ndarray             # N, = the f_z margin (eq. 9)
    friction_margin: np.ndarray  # N, mu f_z - |f_t| (eq. 10)

    MARGINS = ("zmp_margin", "fz", "friction_margin")
    UNITS = {"zmp_margin": "m", "fz": "N", "friction_margin": "N"}

    def worst(self, phase: str | None = None) -> dict[str, tuple[float, float]]:
        """Per margin: (smallest value, time where it occurs), over all samples or one phase's."""
        sel = np.ones(self.t.size, bool) if phase is None else self.phase == phase
        out = {}
        for k in self.MARGINS:
            v = getattr(self, k)[sel]
            i = int(np.nanargmin(v))
            out[k] = (float(v[i]), float(self.t[sel][i]))
        return out

    def violations(self) -> list[str]:
        return [k for k in self.MARGINS if not np.all(getattr(self, k) >= -TOL)]

    @property
    def feasible(self) -> bool:
        return not self.violations()

    def peak_zmp(self, window: tuple[float, float] | None = None) -> tuple[float, float]:
        """(largest |ZMP - RF| (m), time), over all samples or those in window = (t0, t1)."""
        r = np.linalg.norm(self.zmp, axis=1)
        if window is not None:
            r = np.where((self.t >= window[0]) & (self.t <= window[1]), r, -np.inf)
        i = int(np.nanargmax(r))
        return float(r[i]), float(self.t[i])


def check_wrenches(name: str, t, Q6, phases, polygons: dict[str, np.ndarray], mu: float = 1.0,
                   planar: bool = False) -> Report:
    """Check ground wrenches about RF Q6 (N, 6; planar models fill rows x, z, pitch) sampled at t,
    with the phase of each sample and the support polygon of each phase."""
    if not mu > 0:
        raise ValueError(f"mu must be positive, got {mu}")
    t = np.asarray(t, dtype=float)
    Q6 = np.asarray(Q6, dtype=float)
    phases = np.asarray(phases)
    fz = Q6[:, 2]
    zmp = zmp_from_wrench(Q6)
    if planar:
        zmp[:, 1] = 0.0
        ft = np.abs(Q6[:, 0])
    else:
        ft = np.hypot(Q6[:, 0], Q6[:, 1])
    margin = np.empty(t.size)
    for ph in np.unique(phases):
        sel = phases == ph
        poly = polygons[str(ph)]
        if planar:
            lo, hi = poly[:, 0].min(), poly[:, 0].max()
            x = zmp[sel, 0]
            margin[sel] = np.minimum(x - lo, hi - x)
        else:
            margin[sel] = polygon_margin(poly, zmp[sel])
    # a ZMP does not exist without contact force: no margin there
    margin = np.where(fz > 0, margin, -np.inf)
    return Report(name, mu, t, phases, zmp, margin, fz, mu * fz - ft)


def check_motion(sc: Scenario, mu: float = 1.0, dt: float | None = None) -> Report:
    """Sample a scenario every dt (default its own) over [0, duration] and check it."""
    t = sc.times(dt)
    w = sc.wrenches(t)["Q_RF"]
    phases = np.array([sc.phase(x) for x in t])
    polygons = {ph: support_polygon(sc, ph) for ph in set(phases.tolist())}
    return check_wrenches(sc.name, t, w, phases, polygons, mu=mu, planar=sc.planar)


# ----------------------------------------------------------------------------- kinematic reach
@dataclass(frozen=True)
class ReachReport:
    """Inverse kinematics of the B-frame extremity references along the motion.

    Per sample: joint_margin (rad or m) = the smallest distance of a chain joint to its limits
    (negative: outside) and which joint; sigma_min = the smallest singular value of the stacked
    extremity Jacobian (m/rad: near 0 = singular); residual = the pose error left (m, rad).
    """

    name: str
    extremities: tuple[str, ...]
    t: np.ndarray
    joint_margin: np.ndarray
    joint: np.ndarray
    sigma_min: np.ndarray
    residual: np.ndarray
    tol: float = 1e-4

    @property
    def feasible(self) -> bool:
        return bool(np.all(self.joint_margin >= 0.0) and np.all(self.residual <= self.tol))

    def first_violation(self) -> tuple[float, str] | None:
        """(time, joint) of the first sample outside the joint limits or off the task, or None."""
        bad = np.flatnonzero((self.joint_margin < 0.0) | (self.residual > self.tol))
        return None if bad.size == 0 else (float(self.t[bad[0]]), str(self.joint[bad[0]]))

    def worst(self) -> dict[str, tuple[float, float, str]]:
        """(value, time, joint) of the smallest joint margin, smallest sigma_min, largest residual,
        up to the first violation (after it the solution is off the robot's path)."""
        bad = np.flatnonzero((self.joint_margin < 0.0) | (self.residual > self.tol))
        n = self.t.size if bad.size == 0 else bad[0] + 1
        i, j, k = (int(np.argmin(self.joint_margin[:n])), int(np.argmin(self.sigma_min[:n])),
                   int(np.argmax(self.residual[:n])))
        return {"joint_margin": (float(self.joint_margin[i]), float(self.t[i]), str(self.joint[i])),
                "sigma_min": (float(self.sigma_min[j]), float(self.t[j]), str(self.joint[j])),
                "residual": (float(self.residual[k]), float(self.t[k]), str(self.joint[k]))}


def check_reach(sc: Scenario, model, dt: float = 0.01, iterations: int = 6) -> ReachReport:
    """Follow the scenario's B-frame extremity references by inverse kinematics over the union of
    their chain joints (other joints at theta0), from theta0, one Newton solve per sample
    (minimum norm, with a null-space step away from the joint limits for redundant chains).

    For chains with as many joints as task rows (the sagittal HRP-2's hand) the solution is
    the one any controller must follow; for redundant ones (Talos' arms) it shows that one
    solution within the limits exists. Frame-"S" references (the swing foot) are not checked.
    """
    robot = model.manifest.robot
    lo, hi = (np.asarray(x, dtype=float) for x in (robot.theta_min, robot.theta_max))
    names = tuple(n for n, p in sc.extremities.items() if p.frame == "B")
    rows = list(PLANAR_ROWS) if model.planar else list(range(6))
    joints = sorted({j for n in names for j in model.extremity_joints[n]})
    col = {j: c for c, j in enumerate(joints)}
    theta = np.array(sc.theta0, dtype=float)
    zero = np.zeros(model.nj)
    ts = sc.times(dt)
    refs = sc.sample_many(ts)
    mid, span = 0.5 * (lo + hi)[joints], (hi - lo)[joints]
    out = {k: np.zeros(ts.size) for k in ("margin", "sigma", "res")}
    worst_joint = np.empty(ts.size, dtype=object)

    def stacked(th, ref):
        Js, es = [], []
        for n in names:
            x = model.extremity(n, th, zero)
            e = ref.extremities[n]
            J = np.zeros((len(rows), len(joints)))
            for c, j in enumerate(x.joints):
                J[:, col[j]] = x.jac[:, c]
            err6 = np.concatenate([e.pos - x.pose[:3, 3], so3_log(e.rot @ x.pose[:3, :3].T)])
            Js.append(J)
            es.append(err6[rows])
        return np.vstack(Js), np.concatenate(es)

    for i, ref in enumerate(refs):
        if names:
            for it in range(iterations):
                J, e = stacked(theta, ref)
                Jp = np.linalg.pinv(J, rcond=1e-8)
                q = theta[joints]
                step = Jp @ e
                if it < iterations - 2:  # the last two: plain Newton, to converge on the task
                    away = -(q - mid) / span**2              # gradient of -sum ((q - mid) / span)^2 / 2
                    step += (np.eye(len(joints)) - Jp @ J) @ (0.5 * away)
                theta[joints] = q + step
            J, e = stacked(theta, ref)
            out["sigma"][i] = np.linalg.svd(J, compute_uv=False)[-1]
            out["res"][i] = float(np.abs(e).max())
            marg = np.minimum(theta - lo, hi - theta)[joints]
            k = int(np.argmin(marg))
            out["margin"][i], worst_joint[i] = marg[k], model.joint_names[joints[k]]
            if out["res"][i] > 1e-2 or not np.all(np.isfinite(theta)):  # lost the path: stop here
                n = i + 1
                return ReachReport(sc.name, names, ts[:n], out["margin"][:n], worst_joint[:n], out["sigma"][:n],
                                   out["res"][:n])
        else:
            out["margin"][i], out["sigma"][i], worst_joint[i] = np.inf, np.inf, ""
    return ReachReport(sc.name, names, ts, out["margin"], worst_joint, out["sigma"], out["res"])
