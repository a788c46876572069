"""What gets generated: every model term as a symbolic expression, and the C functions that return them.

This is the one place that says what each name means. A C function `<prefix>_<name>` takes
the inputs listed in `inputs` and writes each output, dense and row-major. The combined
`<prefix>_terms` writes every output of every term into one struct; `<prefix>_terms_angle` fills
the same struct with what an angle-mode tick reads (`angle_outputs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .algorithms.ccrba import com, composite_inertias, joint_momenta
from .algorithms.crba import crba
from .algorithms.jacobians import base_jacobian, extremity_jacobian
from .algorithms.kinematics import Kinematics
from .algorithms.rnea import rnea
from ..conventions import G0, PLANAR_ROWS
from .model import Tree


@dataclass(frozen=True)
class Output:
    """One output array: its C name, shape as C expressions and numbers, doc, and expression."""

    name: str
    rows: int
    cols: int
    dims: tuple[str, ...]   # C dimension expressions, e.g. ("NT", "NJ")
    doc: str
    expr: ca.SX
    blocks: int = 0         # 0: flat; else stacked per extremity, declared [NE][rows / NE * cols]


@dataclass(frozen=True)
class Term:
    """One C function: `<prefix>_<name>(inputs..., outputs...)`."""

    name: str
    doc: str
    inputs: tuple[str, ...]
    outputs: tuple[Output, ...]


def rows(expr: ca.SX, planar: bool) -> ca.SX:
    """Keep the nt rows of a 6-row quantity: all of them in 3D, (x, z, pitch) in the plane."""
    return expr[list(PLANAR_ROWS), :] if planar else expr


@dataclass(frozen=True)
class Derived:
    """The symbolic model: the input symbols, every term, and how this backend stacks matrices.

    Expressions are CasADi SX here; the SymPy backend fills the same structure (`model_terms`)
    with SymPy matrices and its own `vstack` and `zeros`.
    """

    theta: object
    dtheta: object
    nt: int
    terms: list[Term]
    vstack: object = ca.vertcat
    zeros: object = ca.SX.zeros
    source: object = None   # backend-specific: the SymPy backend keeps its exact Lagrangian here


def build_terms(tree: Tree, planar: bool, g0: float = G0) -> Derived:
    """Derive every IFPC model term of `tree` symbolically (CasADi) and describe its C function."""
    n = len(tree.joints)
    theta, dtheta = ca.SX.sym("theta", n), ca.SX.sym("dtheta", n)
    kin = Kinematics(tree, theta, dtheta).run()
    composite, turned = composite_inertias(kin)
    momenta = joint_momenta(kin, turned)
    d21, mass_matrix = crba(kin, momenta)
    dyn = rnea(kin, composite, turned, g0)
    base_T, base_J = base_jacobian(kin, tree.base)
    nt = 3 if planar else 6
    exprs = {
        "com": com(composite, tree.mass),
        "momentum": rows(ca.mtimes(d21, dtheta), planar),
        "d21": rows(d21, planar),
        "vc2": rows(dyn["vc2"], planar),
        "g2": rows(dyn["g2"], planar),
        "mass_matrix": mass_matrix,
        "bias": dyn["vc1"],
        "gravity": dyn["g1"],
        "base_pose": base_T,
        "base_jac": rows(base_J, planar),
        "extremities": {},
    }
    for name, frame in tree.extremities.items():
        T, J, acc = extremity_jacobian(kin, tree.base, frame, tree.chains[name])
        exprs["extremities"][name] = (T, rows(J, planar), rows(acc, planar))
    return Derived(theta, dtheta, nt, model_terms(tree, nt, exprs))


def model_terms(tree: Tree, nt: int, exprs: dict) -> list[Term]:
    """The C functions of a model, in order, from its expressions (either backend's).

    `exprs` holds com (3), momentum (nt), d21 (nt x nj), vc2, g2 (nt), mass_matrix (nj x nj),
    bias, gravity (nj), base_pose (4 x 4), base_jac (nt x nj) and extremities: {name: (pose
    (4 x 4), jac (nt x chain), jdot_dtheta (nt))}, with the rows of a planar model already
    reduced to (x, z, pitch).
    """
    n = len(tree.joints)
    ntd = "NT"

    def vec(name, size, dim, doc, expr):
        return Output(name, size, 1, (dim,), doc, expr)

    terms = [
        Term("com", "Centre of mass r_G of the whole robot, in S.", ("theta",), (
            vec("com", 3, "3", "r_G (x, y, z) in S, m", exprs["com"]),)),
        Term("momentum", "Momentum about RF, h_S = (m_T dr_G ; r_G x m_T dr_G + L_G) (eq. 4's iQ), in S.",
             ("theta", "dtheta"), (
            vec("momentum", nt, ntd, "h_S (nt), linear (N s) then angular (N m s)", exprs["momentum"]),)),
        Term("d21", "D21 = d h_S / d dtheta (eq. 14-15), so that Q_inertial = D21 ddtheta + vC2.", ("theta",), (
            Output("d21", nt, n, (ntd, "NJ"), "D21 (nt x nj), row-major", exprs["d21"]),)),
        Term("vc2", "vC2 = dD21/dt dtheta: the velocity part of dh_S/dt (eq. 14-15).", ("theta", "dtheta"), (
            vec("vc2", nt, ntd, "vC2 (nt)", exprs["vc2"]),)),
        Term("g2", "g2 = (m_T g0 e_z ; r_G x m_T g0 e_z): D21 ddtheta + vC2 + g2 = Q_RF (eq. 15).", ("theta",), (
            vec("g2", nt, ntd, "g2 (nt), N and N m", exprs["g2"]),)),
        Term("mass_matrix", "D11: joint-space inertia of the tree rooted at the fixed foot (eq. 13).", ("theta",), (
            Output("mass_matrix", n, n, ("NJ", "NJ"), "D11 (nj x nj), symmetric, row-major", exprs["mass_matrix"]),)),
        Term("bias", "vC1: Coriolis and centrifugal joint torques at the fixed foot (eq. 13).", ("theta", "dtheta"), (
            vec("bias", n, "NJ", "vC1 (nj), N m or N", exprs["bias"]),)),
        Term("gravity", "g1: gravity joint torques at the fixed foot, tau = D11 ddtheta + vC1 + g1 (eq. 13).", ("theta",), (
            vec("gravity", n, "NJ", "g1 (nj), N m or N", exprs["gravity"]),)),
        Term("base_pose", "Pose of the base B in S and its twist Jacobian.", ("theta",), (
            Output("base_pose", 4, 4, ("16",), "homogeneous pose of B in S (4 x 4), row-major", exprs["base_pose"]),
            Output("base_jac", nt, n, (ntd, "NJ"), "(velocity of B's origin ; angular velocity) in S axes (nt x nj), row-major",
                   exprs["base_jac"]),
        )),
    ]
    for name, frame in tree.extremities.items():
        T, J, acc = exprs["extremities"][name]
        k = len(tree.chains[name])
        upper = name.upper()
        terms.append(Term(
            f"extremity_{name}",
            f"Extremity '{name}' (frame {frame.name}) relative to B: pose, Jacobian and J' dtheta (eq. 16), in B axes.",
            ("theta", "dtheta"), (
                Output("pose", 4, 4, ("16",), f"pose of {frame.name} in B (4 x 4), row-major", T),
                Output("jac", nt, k, (ntd, f"{upper}_NC"),
                       f"J (nt x {upper}_NC) over the chain joints {upper}_JOINTS, rows (velocity of the origin ; angular velocity), row-major",
                       J),
                vec("jdot_dtheta", nt, ntd, "J' dtheta (nt): acceleration of the frame in B when ddtheta = 0", acc),
            )))
    return terms


def full_width(derived: Derived, J, joints: list[int], n: int):
    """A chain Jacobian spread to all n joint columns (zero outside the chain)."""
    out = derived.zeros(J.shape[0], n)
    for c, j in enumerate(joints):
        out[:, j] = J[:, c]
    return out


def chain_joints(tree: Tree, name: str) -> list[int]:
    """theta indices of the joints of an extremity's chain, from B outwards."""
    return [tree.bodies[b].joint for b in tree.chains[name]]


def combined_outputs(tree: Tree, derived: Derived) -> list[Output]:
    """The fields of `<prefix>_terms_t`: every term's outputs; extremities stacked, full width."""
    n = len(tree.joints)
    fields: list[Output] = []
    ext: dict[str, list] = {"pose": [], "jac": [], "jdot_dtheta": []}
    for term in derived.terms:
        if not term.name.startswith("extremity_"):
            fields.extend(term.outputs)
            continue
        name = term.name[len("extremity_"):]
        pose, jac, acc = term.outputs
        ext["pose"].append(pose.expr)
        ext["jac"].append(full_width(derived, jac.expr, chain_joints(tree, name), n))
        ext["jdot_dtheta"].append(acc.expr)
    ne = len(tree.extremities)
    if ne:
        nt = derived.nt
        fields.append(Output("ext_pose", ne * 4, 4, ("NE", "16"), "pose of each extremity in B, [e][4 x 4] row-major",
                             derived.vstack(*ext["pose"]), ne))
        fields.append(Output("ext_jac", ne * nt, n, ("NE", "NT * NJ"),
                             "each extremity's Jacobian over all joints (zero off its chain), [e][nt x nj] row-major",
                             derived.vstack(*ext["jac"]), ne))
        fields.append(Output("ext_jdot_dtheta", ne * nt, 1, ("NE", "NT"), "J' dtheta of each extremity, [e][nt]",
                             derived.vstack(*ext["jdot_dtheta"]), ne))
    return fields


def support_joints(tree: Tree) -> list[int]:
    """theta indices of the support chain S -> B (the joints that move B), ascending."""
    return sorted(tree.bodies[b].joint for b in tree.support_path(tree.base.body) if tree.bodies[b].joint >= 0)


# The fields of `<prefix>_terms_t` that `<prefix>_terms_angle` leaves 0: the torque terms of eq. 13,
# which an angle-mode tick (the runtime built with IFPC_TORQUE=0) never reads.
ANGLE_SKIPPED = ("bias", "gravity")


def angle_outputs(tree: Tree, derived: Derived, fields: list[Output]) -> list[Output]:
    """The fields of `<prefix>_terms_t` as `<prefix>_terms_angle` fills them: what an angle-mode tick reads.

    Every field is the combined terms' (the same expressions), except the ANGLE_SKIPPED ones (0)
    and D11 in the rows and columns of the support chain's joints (0): the runtime reads D11 only
    over the joints of the extremity chains, never over the support leg.
    """
    n = len(tree.joints)
    support = set(support_joints(tree))
    keep = [j for j in range(n) if j not in support]
    out = []
    for f in fields:
        if f.name in ANGLE_SKIPPED:
            f = Output(f.name, f.rows, f.cols, f.dims, f.doc, derived.zeros(f.rows, f.cols), f.blocks)
        elif f.name == "mass_matrix":
            m = derived.zeros(n, n)
            for i in keep:
                for j in keep:
                    m[i, j] = f.expr[i, j]
            f = Output(f.name, f.rows, f.cols, f.dims, f.doc, m, f.blocks)
        out.append(f)
    return out
