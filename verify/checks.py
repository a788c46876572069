"""`ifpc verify`: the compiled C of a generated folder against Pinocchio (every term) and MuJoCo (mass, CoM, D11).

The error of a term over all states is reported as the largest absolute difference and as
that difference relative to the largest magnitude of the reference (norm-wise, so that
entries that are zero in the reference do not divide by zero).

A double folder must match to one tolerance (`--tol`, 1e-10). A float folder (`ifpc derive
--real float`) is compared with the same double references, term by term against
FLOAT_BUDGET (docs/float.md): its error is float rounding, not a derivation error.
"""

from __future__ import annotations

import fnmatch
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ifpc.conventions import PLANAR_ROWS
from ifpc.derive.config import ConfigError, RobotConfig, folder_config
from ifpc.runtime import load
from ifpc.sim.mjcheck import build_model, mujoco_momentum, mujoco_terms
from ifpc.sim.mjmodel import ModelRejected

from .reference import PinocchioReference


# Largest relative error (as Error.rel) a float build may have against Pinocchio in double, by
# term name (fnmatch patterns; docs/float.md). Float rounding is u = 2^-24 = 6.0e-8 per operation,
# theta and dtheta included (rounded to float on the way in). Worst errors measured over 7000
# random states of each bundled robot (seeds 0-3):
# * configuration terms (CoM, poses, Jacobians, D21, D11, g1, g2): 1.0e-6 (~17 u: a rounded joint
#   angle times a lever arm, plus one rounding per body of the chain or of the inertia sum);
# * velocity terms (h_S, vC2, vC1, J' dtheta, Q_RF with ddtheta): 4.2e-6 (~70 u: sums of signed
#   dtheta_i dtheta_j products that partly cancel, relative to the largest entry).
# Each budget is about 10x the worst measured error of its group, so a failure means something
# other than float rounding changed.
FLOAT_BUDGET: dict[str, float] = {
    "mass": 1e-6,                        # the manifest's double total mass (the header's float macro is within u)
    "com": 1e-5,
    "d21": 1e-5,
    "g2": 1e-5,
    "mass_matrix": 1e-5,
    "gravity": 1e-5,
    "base_pose": 1e-5,
    "base_pose.jac": 1e-5,
    "extremity.*.pose": 1e-5,
    "extremity.*.jac": 1e-5,
    "momentum": 5e-5,
    "vc2": 5e-5,
    "bias": 5e-5,
    "extremity.*.jdot_dtheta": 5e-5,
    "Q_RF = D21 ddth + vC2 + g2": 5e-5,
    # <prefix>_terms_angle, field by field (check_terms_angle): as the same terms above
    "terms_angle.momentum": 5e-5,
    "terms_angle.vc2": 5e-5,
    "terms_angle.ext_jdot_dtheta": 5e-5,
    "terms_angle.*": 1e-5,
    "terms_angle = terms": 1e-12,       # the same expressions in the same real type
}


def float_budget(term: str) -> float:
    """The FLOAT_BUDGET entry of a term name (first matching pattern); KeyError if none matches."""
    for pattern, tol in FLOAT_BUDGET.items():
        if fnmatch.fnmatchcase(term, pattern):
            return tol
    raise KeyError(f"no float error budget for term {term!r}")


@dataclass
class Error:
    """Worst absolute and relative error of one term over the states checked."""

    abs: float = 0.0
    rel: float = 0.0
    scale: float = 0.0
    states: int = 0

    def add(self, ours, ref) -> None:
        ours, ref = np.asarray(ours, float), np.asarray(ref, float)
        if ours.shape != ref.shape:
            raise AssertionError(f"shape {ours.shape} != reference shape {ref.shape}")
        err = float(np.max(np.abs(ours - ref))) if ours.size else 0.0
        if not np.all(np.isfinite(ours)):
            err = float("inf")
        scale = float(np.max(np.abs(ref))) if ref.size else 0.0
        self.abs = max(self.abs, err)
        self.scale = max(self.scale, scale)
        self.rel = max(self.rel, err / max(scale, 1e-300) if err else 0.0)
        self.states += 1


@dataclass
class Report:
    """Errors by term name, for one reference."""

    reference: str
    tol: float
    errors: dict[str, Error] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    budget: bool = False  # True: each term has its own tolerance, float_budget(name), instead of tol

    def add(self, name: str, ours, ref) -> None:
        self.errors.setdefault(name, Error()).add(ours, ref)

    def tol_of(self, name: str) -> float:
        return float_budget(name) if self.budget else self.tol

    @property
    def ok(self) -> bool:
        return not self.problems and all(e.rel <= self.tol_of(n) for n, e in self.errors.items())

    def table(self) -> str:
        if self.budget:
            return self._budget_table()
        lines = [f"{self.reference}: max rel error allowed {self.tol:.0e}",
                 f"  {'term':36s} {'max abs err':>12s} {'max rel err':>12s} {'states':>7s}  result"]
        for name, e in self.errors.items():
            verdict = "ok" if e.rel <= self.tol else "FAIL"
            lines.append(f"  {name:36s} {e.abs:12.3e} {e.rel:12.3e} {e.states:7d}  {verdict}")
        lines.extend(f"  FAIL: {p}" for p in self.problems)
        return "\n".join(lines)

    def _budget_table(self) -> str:
        lines = [f"{self.reference}: float build, max rel error allowed per term (FLOAT_BUDGET, docs/float.md)",
                 f"  {'term':36s} {'max abs err':>12s} {'max rel err':>12s} {'budget':>8s} {'states':>7s}  result"]
        for name, e in self.errors.items():
            tol = self.tol_of(name)
            verdict = "ok" if e.rel <= tol else "FAIL"
            lines.append(f"  {name:36s} {e.abs:12.3e} {e.rel:12.3e} {tol:8.0e} {e.states:7d}  {verdict}")
        lines.extend(f"  FAIL: {p}" for p in self.problems)
        return "\n".join(lines)


def check_pinocchio(model, config: RobotConfig, states: int, seed: int, tol: float, progress=None,
                    budget: bool = False) -> Report:
    """Every term of the compiled folder against ifpc.verify.reference on seeded random states.

    budget=True (float folders): each term against its FLOAT_BUDGET entry instead of tol.
    """
    ref = PinocchioReference(
        config.model_path, joint_names=model.joint_names, locked=config.locked,
        support_frame=config.support_frame, support_offset=config.support_offset,
        base_frame=config.base_frame, extremities={e.name: e.frame for e in config.extremities},
        extremity_offsets={e.name: e.offset for e in config.extremities}, planar=config.planar)
    rep = Report("Pinocchio (free-flyer model, support-foot constraint eliminated)", tol, budget=budget)
    if abs(model.mass - ref.mass) > rep.tol_of("mass") * ref.mass:
        rep.problems.append(f"mass {model.mass!r} != Pinocchio {ref.mass!r}")
    rep.add("mass", np.array([model.mass]), np.array([ref.mass]))
    rng = np.random.default_rng(seed)
    for _ in range(states):
        th, dth, ddth = ref.random_state(rng)
        # Pinocchio's terms at this state, by `<prefix>_terms_t` field name (check_terms_angle reads them too)
        r = {"com": ref.com(th), "momentum": ref.momentum(th, dth), "d21": ref.d21(th), "vc2": ref.vc2(th, dth),
             "g2": ref.g2(th), "mass_matrix": ref.mass_matrix(th)}
        r["base_pose"], r["base_jac"] = ref.base_pose(th)
        r_ext = {name: ref.extremity(name, th, dth) for name in model.extremity_names}
        rep.add("com", model.com(th), r["com"])
        rep.add("momentum", model.momentum(th, dth), r["momentum"])
        rep.add("d21", model.d21(th), r["d21"])
        rep.add("vc2", model.vc2(th, dth), r["vc2"])
        rep.add("g2", model.g2(th), r["g2"])
        q_rf_ref = r["d21"] @ ddth + r["vc2"] + r["g2"]
        rep.add("Q_RF = D21 ddth + vC2 + g2", model.d21(th) @ ddth + model.vc2(th, dth) + model.g2(th), q_rf_ref)
        rep.add("mass_matrix", model.mass_matrix(th), r["mass_matrix"])
        rep.add("bias", model.bias(th, dth), ref.bias(th, dth))
        rep.add("gravity", model.gravity(th), ref.gravity(th))
        pose, jac = model.base_pose(th)
        rep.add("base_pose", pose, r["base_pose"])
        rep.add("base_pose.jac", jac, r["base_jac"])
        for name in model.extremity_names:
            ours = model.extremity(name, th, dth)
            rp, rj, ra, rjoints = r_ext[name]
            if list(ours.joints) != list(rjoints):
                rep.problems.append(f"extremity {name}: chain joints {ours.joints} != Pinocchio {list(rjoints)}")
            rep.add(f"extremity.{name}.pose", ours.pose, rp)
            rep.add(f"extremity.{name}.jac", ours.jac, rj)
            rep.add(f"extremity.{name}.jdot_dtheta", ours.jdot_dtheta, ra)
        if _has_terms_angle(model):
            check_terms_angle(model, th, dth, r, r_ext, rep)
        if progress:
            progress()
    return rep


def _has_terms_angle(model) -> bool:
    return any(f.name == "terms_angle" for f in model.manifest.functions)


def terms_struct(model, flat) -> dict[str, np.ndarray]:
    """The fields of a flat `<prefix>_terms_t` (MANIFEST terms_fields, in struct order), shaped (rows, cols) or (rows,)."""
    out, k = {}, 0
    for f in model.manifest.terms_fields:
        a = np.asarray(flat[k:k + f.size], float)
        out[f.name] = a.reshape(f.rows, f.cols) if f.cols > 1 else a
        k += f.size
    return out


def check_terms_angle(model, th, dth, r: dict[str, np.ndarray], r_ext: dict[str, tuple], rep: Report) -> None:
    """`<prefix>_terms_angle` at one state: every field it writes against Pinocchio (as the term functions are;
    r: Pinocchio's terms at (th, dth) by field name, r_ext: PinocchioReference.extremity of each extremity)
    and against `<prefix>_terms` (the same expressions, equal to the last bit: reported as the largest
    difference, "terms_angle = terms"); what it leaves 0 (bias, gravity, D11 in the rows and columns of the
    support chain S -> B, the joints that move B) must be exactly 0."""
    angle = terms_struct(model, model.call("terms_angle", th, dth)[0])
    full = model.terms(th, dth)
    support = np.flatnonzero(np.any(r["base_jac"] != 0.0, axis=0))
    keep = np.setdiff1d(np.arange(model.nj), support)
    mm = angle["mass_matrix"]
    zero = [f"{k}" for k in ("bias", "gravity") if np.any(angle[k] != 0.0)]
    if np.any(mm[support, :] != 0.0) or np.any(mm[:, support] != 0.0):
        zero.append("mass_matrix rows / columns of the support chain")
    if zero:
        rep.problems.append(f"terms_angle: not 0 where documented: {', '.join(zero)}")
    for name in ("com", "momentum", "d21", "vc2", "g2", "base_pose", "base_jac"):
        rep.add(f"terms_angle.{name}", angle[name], r[name])
    rep.add("terms_angle.mass_matrix", mm[np.ix_(keep, keep)], r["mass_matrix"][np.ix_(keep, keep)])
    nt = model.nt
    for e, name in enumerate(model.extremity_names):
        rp, rj, ra, rjoints = r_ext[name]
        wide = np.zeros((nt, model.nj))
        wide[:, list(rjoints)] = rj
        rep.add("terms_angle.ext_pose", angle["ext_pose"][4 * e:4 * e + 4], rp)
        rep.add("terms_angle.ext_jac", angle["ext_jac"][nt * e:nt * e + nt], wide)
        rep.add("terms_angle.ext_jdot_dtheta", angle["ext_jdot_dtheta"][nt * e:nt * e + nt], ra)
    mask = {k: np.ones(np.shape(v), bool) for k, v in full.items()}
    for k in ("bias", "gravity"):
        mask[k][:] = False
    mask["mass_matrix"][:] = False
    mask["mass_matrix"][np.ix_(keep, keep)] = True
    rep.add("terms_angle = terms", np.concatenate([angle[k][mask[k]] for k in full]),
            np.concatenate([full[k][mask[k]] for k in full]))


def check_mujoco(model, config: RobotConfig, states: int, seed: int, tol: float = 1e-9, budget: bool = False) -> Report:
    """Total mass, CoM, D11 (foot held, armature removed) and the momentum about RF (mj_subtreeVel,
    base velocity from the support constraint) against MuJoCo's own model of the same file.

    budget=True (float folders): each term against its FLOAT_BUDGET entry instead of tol.
    """
    mj = build_model(config.model_path)
    ref = PinocchioReference(
        config.model_path, joint_names=model.joint_names, locked=config.locked,
        support_frame=config.support_frame, support_offset=config.support_offset,
        base_frame=config.base_frame, extremities={}, planar=config.planar)
    rep = Report("MuJoCo (mj_fullM, mj_subtreeVel with the support foot held, armature removed)", tol, budget=budget)
    rng = np.random.default_rng(seed + 1)
    held = dict(joint_names=model.joint_names, locked=config.locked, support_frame=config.support_frame,
                support_offset=np.asarray(config.support_offset), model=mj)
    rows = list(PLANAR_ROWS) if model.planar else slice(None)
    for _ in range(states):
        th, dth, _ = ref.random_state(rng)
        out = mujoco_terms(config.model_path, theta=th, **held)
        rep.add("mass", np.array([model.mass]), np.array([out["mass"]]))
        rep.add("com", model.com(th), out["com"])
        rep.add("mass_matrix", model.mass_matrix(th), out["mass_matrix"])
        rep.add("momentum", model.momentum(th, dth), mujoco_momentum(config.model_path, theta=th, dtheta=dth, **held)[rows])
    return rep


def verify_folder(folder, *, states: int = 200, seed: int = 0, tol: float = 1e-10, mujoco: bool = True,
                  mujoco_states: int = 20, out=None) -> int:
    """Run both checks on a folder and print their tables; 0 if every term is within tolerance.

    A float folder is checked against FLOAT_BUDGET, term by term (tol then applies to double folders only).
    """
    out = out or sys.stdout
    folder = Path(folder)
    if states < 1:
        raise ConfigError(f"--states: expected a positive number, got {states}")
    _, config = folder_config(folder)
    model = load(folder)
    budget = getattr(model, "real", "double") == "float"
    with tqdm(total=states, desc=f"verify {model.name} vs Pinocchio", unit="state", file=sys.stderr,
              disable=None, leave=False) as bar:
        reports = [check_pinocchio(model, config, states, seed, tol, progress=bar.update, budget=budget)]
    print(reports[0].table(), file=out)
    rejected = None
    if mujoco:
        try:
            reports.append(check_mujoco(model, config, min(states, mujoco_states), seed, budget=budget))
        except ModelRejected as exc:   # MuJoCo's compiler refused the model file
            rejected = str(exc)
        else:
            print(reports[-1].table(), file=out)
    if rejected is not None:
        print(f"ifpc: {rejected}", file=sys.stderr)
    ok = all(r.ok for r in reports) and rejected is None
    what = f"float build, {states} random states" if budget else f"{states} random states"
    print(f"{model.name}: {'PASS' if ok else 'FAIL'} ({what}, seed {seed})", file=out)
    return 2 if rejected is not None else 0 if ok else 1
