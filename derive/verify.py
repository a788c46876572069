"""`ifpc verify`: the compiled C of a generated folder against Pinocchio (every term) and MuJoCo (mass, CoM, D11).

The error of a term over all states is reported as the largest absolute difference and as
that difference relative to the largest magnitude of the reference (norm-wise, so that
entries that are zero in the reference do not divide by zero).
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import ConfigError, RobotConfig, load_config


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

    def add(self, name: str, ours, ref) -> None:
        self.errors.setdefault(name, Error()).add(ours, ref)

    @property
    def ok(self) -> bool:
        return not self.problems and all(e.rel <= self.tol for e in self.errors.values())

    def table(self) -> str:
        lines = [f"{self.reference}: max rel error allowed {self.tol:.0e}",
                 f"  {'term':36s} {'max abs err':>12s} {'max rel err':>12s} {'states':>7s}  result"]
        for name, e in self.errors.items():
            verdict = "ok" if e.rel <= self.tol else "FAIL"
            lines.append(f"  {name:36s} {e.abs:12.3e} {e.rel:12.3e} {e.states:7d}  {verdict}")
        lines.extend(f"  FAIL: {p}" for p in self.problems)
        return "\n".join(lines)


def folder_config(folder: Path) -> tuple[dict, RobotConfig]:
    """The manifest of a generated folder and the robot config it was derived from."""
    manifest_path = folder / "MANIFEST.json"
    if not manifest_path.is_file():
        raise ConfigError(f"{folder}: no MANIFEST.json (not a folder written by `ifpc derive`)")
    manifest = json.loads(manifest_path.read_text())
    cfg_path = (folder / manifest["config"]["file"]).resolve()
    if not cfg_path.is_file():
        raise ConfigError(f"{manifest_path}: config '{manifest['config']['file']}' not found next to the folder")
    config = load_config(cfg_path)
    if hashlib.sha256(config.text.encode()).hexdigest() != manifest["config"]["sha256"]:
        raise ConfigError(f"{cfg_path}: changed since {folder} was generated; run `ifpc derive {cfg_path}` first")
    if config.model_sha256 != manifest["model"]["sha256"]:
        raise ConfigError(f"{config.model_path}: model file changed since {folder} was generated; run `ifpc derive` first")
    return manifest, config


def check_pinocchio(model, config: RobotConfig, states: int, seed: int, tol: float, progress=None) -> Report:
    """Every term of the compiled folder against ifpc.derive.reference on seeded random states."""
    from .reference import PinocchioReference

    ref = PinocchioReference(
        config.model_path, joint_names=model.joint_names, locked=config.locked,
        support_frame=config.support_frame, support_offset=config.support_offset,
        base_frame=config.base_frame, extremities={e.name: e.frame for e in config.extremities},
        planar=config.planar)
    rep = Report("Pinocchio (free-flyer model, support-foot constraint eliminated)", tol)
    if abs(model.mass - ref.mass) > tol * ref.mass:
        rep.problems.append(f"mass {model.mass!r} != Pinocchio {ref.mass!r}")
    rep.add("mass", np.array([model.mass]), np.array([ref.mass]))
    rng = np.random.default_rng(seed)
    for _ in range(states):
        th, dth, ddth = ref.random_state(rng)
        rep.add("com", model.com(th), ref.com(th))
        rep.add("momentum", model.momentum(th, dth), ref.momentum(th, dth))
        rep.add("d21", model.d21(th), ref.d21(th))
        rep.add("vc2", model.vc2(th, dth), ref.vc2(th, dth))
        rep.add("g2", model.g2(th), ref.g2(th))
        q_rf_ref = ref.d21(th) @ ddth + ref.vc2(th, dth) + ref.g2(th)
        rep.add("Q_RF = D21 ddth + vC2 + g2", model.d21(th) @ ddth + model.vc2(th, dth) + model.g2(th), q_rf_ref)
        rep.add("mass_matrix", model.mass_matrix(th), ref.mass_matrix(th))
        rep.add("bias", model.bias(th, dth), ref.bias(th, dth))
        rep.add("gravity", model.gravity(th), ref.gravity(th))
        pose, jac = model.base_pose(th)
        rpose, rjac = ref.base_pose(th)
        rep.add("base_pose", pose, rpose)
        rep.add("base_pose.jac", jac, rjac)
        for name in model.extremity_names:
            ours = model.extremity(name, th, dth)
            rp, rj, ra, rjoints = ref.extremity(name, th, dth)
            if list(ours.joints) != list(rjoints):
                rep.problems.append(f"extremity {name}: chain joints {ours.joints} != Pinocchio {list(rjoints)}")
            rep.add(f"extremity.{name}.pose", ours.pose, rp)
            rep.add(f"extremity.{name}.jac", ours.jac, rj)
            rep.add(f"extremity.{name}.jdot_dtheta", ours.jdot_dtheta, ra)
        if progress:
            progress()
    return rep


def check_mujoco(model, config: RobotConfig, states: int, seed: int, tol: float = 1e-9) -> Report:
    """Total mass, CoM and D11 (foot held, armature removed) against MuJoCo's own model of the same file."""
    from ifpc.sim.mjcheck import build_model, mujoco_terms

    from .reference import PinocchioReference

    mj = build_model(config.model_path)
    ref = PinocchioReference(
        config.model_path, joint_names=model.joint_names, locked=config.locked,
        support_frame=config.support_frame, support_offset=config.support_offset,
        base_frame=config.base_frame, extremities={}, planar=config.planar)
    rep = Report("MuJoCo (mj_fullM with the support foot held, armature removed)", tol)
    rng = np.random.default_rng(seed + 1)
    for _ in range(states):
        th, _, _ = ref.random_state(rng)
        out = mujoco_terms(config.model_path, joint_names=model.joint_names, locked=config.locked,
                           support_frame=config.support_frame, support_offset=np.asarray(config.support_offset),
                           theta=th, model=mj)
        rep.add("mass", np.array([model.mass]), np.array([out["mass"]]))
        rep.add("com", model.com(th), out["com"])
        rep.add("mass_matrix", model.mass_matrix(th), out["mass_matrix"])
    return rep


def verify_folder(folder, *, states: int = 200, seed: int = 0, tol: float = 1e-10, mujoco: bool = True,
                  mujoco_states: int = 20, out=None) -> int:
    """Run both checks on a folder and print their tables; 0 if every term is within tolerance."""
    from tqdm import tqdm

    from ifpc.runtime import load

    out = out or sys.stdout
    folder = Path(folder)
    if states < 1:
        raise ConfigError(f"--states: expected a positive number, got {states}")
    _, config = folder_config(folder)
    model = load(folder)
    with tqdm(total=states, desc=f"verify {model.name} vs Pinocchio", unit="state", file=sys.stderr,
              disable=None, leave=False) as bar:
        reports = [check_pinocchio(model, config, states, seed, tol, progress=bar.update)]
    if mujoco:
        reports.append(check_mujoco(model, config, min(states, mujoco_states), seed))
    for rep in reports:
        print(rep.table(), file=out)
    ok = all(r.ok for r in reports)
    print(f"{model.name}: {'PASS' if ok else 'FAIL'} ({states} random states, seed {seed})", file=out)
    return 0 if ok else 1
