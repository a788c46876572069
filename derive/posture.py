"""The standing posture of a config without [posture], solved (the one-foot and walking scenarios
start from it).

* The feet: both soles flat on the ground, side by side at the model's own stance width (the y
  distance of the two sole frames with every joint at zero), the support sole frame at the origin.
* The height: the hip lowered by KNEE_DROP of the leg length (hip joint to sole at zero) below
  its straight-leg height, so the knees bend and eq. 19 stays away from the straight-knee
  singularity.
* The balance: the CoM over the middle of the feet (over the support sole's centre with one foot).
* Every other joint at a neutral value: zero, clipped into its limits with a margin of
  NEUTRAL_MARGIN of its range.
The file's root body keeps its orientation (upright); the leg joints are found by Gauss-Newton on
these equations, in the Pinocchio model of the file.
"""

from __future__ import annotations

import numpy as np

from .config import ConfigError, RobotConfig

KNEE_DROP = 0.08        # fraction of the leg length the hip is lowered below its straight-leg height
NEUTRAL_MARGIN = 0.1    # fraction of a joint's range kept between a neutral value and its limits
_TOL = 1e-10            # m or rad: residual of a solved posture
_ITERATIONS = 100


def neutral(lo: float, hi: float) -> float:
    """Zero, clipped into [lo, hi] with a margin of NEUTRAL_MARGIN of the range (infinite limits: no margin)."""
    span = hi - lo
    m = NEUTRAL_MARGIN * span if np.isfinite(span) else 0.0
    return float(np.clip(0.0, lo + m, hi - m))


def solve_posture(config: RobotConfig, tree, model, r_fid: int, l_fid: int | None, l_offset) -> dict[str, float]:
    """Joint name -> value of the standing posture (see module docstring) in the Pinocchio model of
    the file (locked joints merged), r_fid / l_fid the frames of the two soles (l_offset: the
    second foot's offset); ConfigError when it cannot stand."""
    import pinocchio as pin

    data = model.createData()
    where = str(config.path)
    joints = {j.name: j for j in tree.joints}
    q = pin.neutral(model)          # every joint at zero: the straight-leg reference of the height and width
    qidx = {model.names[j]: model.joints[j].idx_q for j in range(1, model.njoints)}

    # the leg joints: the support chain from B down to S, then the second foot's chain B -> second foot
    legs = []
    b = tree.base.body
    while tree.bodies[b].parent >= 0:
        legs.append(tree.bodies[b].joint)
        b = tree.bodies[b].parent
    n_support = len(legs)
    if tree.stance.second_foot is not None:
        legs += [tree.bodies[k].joint for k in tree.chains[tree.stance.second_foot]]
    names = [tree.joints[k].name for k in legs]
    nt = 3 if config.planar else 6
    if n_support < nt:   # no leg to stand on (a derivation-only model): every joint neutral
        return {name: neutral(j.lower, j.upper) for name, j in joints.items()}
    cols = [model.joints[model.getJointId(n)].idx_v for n in names]

    r_off = pin.SE3(np.eye(3), np.asarray(config.support_offset, float))
    l_off = pin.SE3(np.eye(3), np.asarray(l_offset if l_offset is not None else (0.0, 0.0, 0.0), float))

    def place(fid, off):
        return data.oMf[fid] * off

    pin.framesForwardKinematics(model, data, q)
    R0 = place(r_fid, r_off)
    width = 0.0
    if l_fid is not None:
        width = float((place(l_fid, l_off).translation - R0.translation)[1])
    hip = data.oMi[model.getJointId(names[0])]   # the support chain's joint next to B
    leg = float(np.linalg.norm(hip.translation - R0.translation))
    height = -float(R0.translation[2]) - KNEE_DROP * leg
    for name, j in joints.items():
        q[qidx[name]] = neutral(j.lower, j.upper)
    sole = tree.stance.sole
    centre = np.zeros(2) if sole is None else sole.centre
    target_com = np.array([centre[0], width / 2 if l_fid is not None else centre[1]])

    root = model.inertias[0]   # the file's root link, fixed to the universe: centerOfMass leaves it out

    def whole_com(q):
        c = pin.centerOfMass(model, data, q)
        m = data.mass[0]
        return (m * c + root.mass * root.lever) / (m + root.mass)

    def residual(q):
        pin.framesForwardKinematics(model, data, q)
        R = place(r_fid, r_off)
        res = [pin.log3(R.rotation)[[1]] if config.planar else pin.log3(R.rotation),
               [-R.translation[2] - height]]
        c = whole_com(q) - R.translation
        res.append(c[[0]] - target_com[[0]] if config.planar else c[:2] - target_com)
        if l_fid is not None:
            L = place(l_fid, l_off)
            res += [pin.log3(L.rotation), L.translation - R.translation - [0.0, width, 0.0]]
        return np.concatenate(res)

    for _ in range(_ITERATIONS):
        r = residual(q)
        if np.max(np.abs(r)) < _TOL:
            break
        J = np.zeros((r.size, len(cols)))
        for k, c in enumerate(cols):   # central differences of the residual, one leg joint at a time
            dq = np.zeros(model.nv)
            dq[c] = 1e-7
            J[:, k] = (residual(pin.integrate(model, q, dq)) - residual(pin.integrate(model, q, -dq))) / 2e-7
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        dq = np.zeros(model.nv)
        dq[cols] = step
        q = pin.integrate(model, q, dq)
    r = residual(q)
    if np.max(np.abs(r)) > 1e-6:
        raise ConfigError(f"{where}: key 'posture': no standing posture found (residual {np.max(np.abs(r)):.2g}: the legs "
                          f"cannot reach the ground flat {height:.3f} m below the root with the CoM over the feet); "
                          f"give a [posture] table")
    out = {}
    for name, j in joints.items():
        v = float(q[qidx[name]])
        if not j.lower - 1e-9 <= v <= j.upper + 1e-9:
            raise ConfigError(f"{where}: key 'posture': the standing posture needs joint '{name}' at {v:.4f}, outside "
                              f"its limits [{j.lower:.4f}, {j.upper:.4f}]; give a [posture] table")
        out[name] = v
    return out
