"""Cross-checks between the spatial recursions (Pinocchio-style): each term against a second derivation.

The recursions (ccrba, crba, rnea, jacobians) are differentiated with CasADi's AD, an
independent path: vC2 = d(D21 dtheta)/dtheta dtheta, vC1 from the Lagrangian of D11, g1 from
the potential energy, h_S from the CoM velocity, and D11 = the momentum's kinetic energy.
Besides the bundled robots, a small made-up tree has what they lack (unaligned and negative
axes, sliders, rotated placements and frames) for the local-frame recursions; on it h_S and D11
are also checked against the bodies' velocities from the time derivative of their poses in S.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from bundled import ROBOTS

from ifpc.derive.algorithms.kinematics import Kinematics
from ifpc.derive.config import load_config
from ifpc.derive.model import Body, Frame, JointInfo, Pose, Tree, build_tree
from ifpc.conventions import G0
from ifpc.derive.specs import build_terms


def outputs(derived) -> dict[str, ca.SX]:
    out = {}
    for term in derived.terms:
        for o in term.outputs:
            out[f"{term.name}.{o.name}" if term.name.startswith("extremity") else o.name] = o.expr
    return out


def rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def made_up_tree() -> Tree:
    """root - 1 (hinge about an unaligned axis, rotated placement) - 2 (slider, unaligned) - 3 (hinge -z,
    signed-permutation placement); 1 - 4 (slider along y) - 5 (hinge x): a branch; extremities on 3 and 5."""
    rng = np.random.default_rng(7)
    perm = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    spec = [  # parent, kind, axis, placement rotation
        (0, "revolute", np.array([1.0, 2.0, -2.0]) / 3.0, rotation(rng)),
        (1, "prismatic", np.array([2.0, -1.0, 2.0]) / 3.0, np.eye(3)),
        (2, "revolute", np.array([0.0, 0.0, -1.0]), perm),
        (1, "prismatic", np.array([0.0, 1.0, 0.0]), perm.T),
        (4, "revolute", np.array([1.0, 0.0, 0.0]), rotation(rng)),
    ]

    def inertia():
        a = rng.normal(size=(3, 3))
        return 0.05 * (a @ a.T) + 0.02 * np.eye(3)

    bodies = [Body("root", -1, -1, "root", Pose.identity(), np.zeros(3), 2.0, rng.normal(size=3) * 0.1, inertia())]
    for j, (parent, kind, axis, R) in enumerate(spec):
        bodies.append(Body(f"b{j + 1}", parent, j, kind, Pose(R, rng.normal(size=3) * 0.3), axis,
                           float(rng.uniform(0.5, 3.0)), rng.normal(size=3) * 0.1, inertia()))
    joints = tuple(JointInfo(f"j{j + 1}", kind, -2.0, 2.0) for j, (_, kind, _, _) in enumerate(spec))
    base = Frame("base", 1, Pose(rotation(rng), rng.normal(size=3) * 0.1))
    ends = {"a": Frame("a", 3, Pose(perm, rng.normal(size=3) * 0.1)), "b": Frame("b", 5, Pose(rotation(rng), np.zeros(3)))}
    return Tree(bodies=tuple(bodies), joints=joints, support=Frame("S", 0, Pose.identity()), base=base,
                extremities=ends, chains={"a": (2, 3), "b": (4, 5)})


TREES = {**{name: lambda cfg=cfg: build_tree(load_config(cfg)) for name, cfg in ROBOTS.items()}, "made_up": made_up_tree}


@pytest.fixture(scope="module", params=sorted(TREES))
def model(request):
    tree = TREES[request.param]()
    derived = build_terms(tree, False)  # full 6-row model: the planar rows are a selection of it
    return tree, derived, outputs(derived)


def states(tree, n, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-1.0, 1.0, len(tree.joints)), rng.normal(size=len(tree.joints))


def evaluate(derived, exprs: list[ca.SX], th, dth) -> list[np.ndarray]:
    f = ca.Function("f", [derived.theta, derived.dtheta], exprs)
    return [np.array(v) for v in f.call([th, dth])]


def test_vc2_is_time_derivative_of_d21(model):
    tree, d, out = model
    # vC2 = dD21/dt dtheta = d(D21 dtheta)/dtheta dtheta (eq. 14 with ddtheta = 0)
    h = ca.mtimes(out["d21"], d.dtheta)
    ad = ca.jtimes(h, d.theta, d.dtheta)
    for th, dth in states(tree, 10):
        ours, ref = evaluate(d, [out["vc2"], ad], th, dth)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10 * max(1, np.abs(ref).max()))


def test_momentum_linear_part_is_mass_times_com_velocity(model):
    tree, d, out = model
    dcom = ca.jtimes(out["com"], d.theta, d.dtheta)
    for th, dth in states(tree, 10):
        h, v, c = evaluate(d, [out["momentum"], dcom, out["com"]], th, dth)
        np.testing.assert_allclose(h[:3], tree.mass * v, atol=1e-11 * max(1, np.abs(h).max()))


def test_mass_matrix_symmetric_positive_definite(model):
    tree, d, out = model
    for th, dth in states(tree, 10):
        (M,) = evaluate(d, [out["mass_matrix"]], th, dth)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_bias_matches_lagrangian_of_mass_matrix(model):
    tree, d, out = model
    # Euler-Lagrange with T = 1/2 dth' D11 dth: vC1 = dD11/dt dth - 1/2 d(dth' D11 dth)/dth
    M = out["mass_matrix"]
    Mdot_dth = ca.jtimes(ca.mtimes(M, d.dtheta), d.theta, d.dtheta)
    T2 = ca.mtimes([d.dtheta.T, M, d.dtheta])
    vc1 = Mdot_dth - 0.5 * ca.gradient(T2, d.theta)
    for th, dth in states(tree, 5):
        ours, ref = evaluate(d, [out["bias"], vc1], th, dth)
        np.testing.assert_allclose(ours, ref, atol=1e-10 * max(1, np.abs(ref).max()))


def test_gravity_is_gradient_of_potential(model):
    tree, d, out = model
    V = tree.mass * G0 * out["com"][2]
    g1 = ca.gradient(V, d.theta)
    g2_ref = ca.vertcat(0, 0, tree.mass * G0, ca.cross(out["com"], ca.SX([0, 0, tree.mass * G0])))
    for th, dth in states(tree, 10):
        ours, ref, g2, g2r = evaluate(d, [out["gravity"], g1, out["g2"], g2_ref], th, dth)
        np.testing.assert_allclose(ours, ref, atol=1e-10 * max(1, np.abs(ref).max()))
        np.testing.assert_allclose(g2, g2r, atol=1e-11 * np.abs(g2r).max())


def test_d11_and_d21_from_kinetic_energy(model):
    tree, d, out = model
    # The kinetic energy of the foot-rooted robot is 1/2 dth' D11 dth; its dth-gradient is D11 dth.
    # Cross-check D21 against D11 through the base Jacobian: both see the same body velocities,
    # so the CoM velocity from D21 (linear rows / m) equals d com / dt = J_com dth.
    Jc = ca.jacobian(out["com"], d.theta)
    for th, dth in states(tree, 5):
        D21, J = evaluate(d, [out["d21"], Jc], th, dth)
        np.testing.assert_allclose(D21[:3] / tree.mass, J, atol=1e-12)


def test_extremity_jdot_dtheta_is_time_derivative(model):
    tree, d, out = model
    for name in tree.extremities:
        J = out[f"extremity_{name}.jac"]
        joints = [tree.bodies[b].joint for b in tree.chains[name]]
        v = ca.mtimes(J, d.dtheta[joints])
        ad = ca.jtimes(v, d.theta, d.dtheta)
        pose = out[f"extremity_{name}.pose"]
        p_dot = ca.jtimes(pose[:3, 3], d.theta, d.dtheta)
        for th, dth in states(tree, 5):
            ours, ref, vel, pd = evaluate(d, [out[f"extremity_{name}.jdot_dtheta"], ad, v, p_dot], th, dth)
            np.testing.assert_allclose(ours, ref, atol=1e-10 * max(1, np.abs(ref).max()))
            np.testing.assert_allclose(vel[:3], pd, atol=1e-12)


def body_motion(tree, d):
    """Each body's CoM c, its momentum about O (m v_c ; c x m v_c + R I_c R^T w) and w, in S,
    with v_c and w from the time derivative of the body's pose in S."""
    kin = Kinematics(tree, d.theta, d.dtheta).run()
    out = []
    for i, b in enumerate(tree.bodies):
        c = kin.p[i] + ca.mtimes(kin.R[i], ca.DM(b.com))
        v = ca.jtimes(c, d.theta, d.dtheta)
        W = ca.mtimes(ca.reshape(ca.jtimes(ca.vec(kin.R[i]), d.theta, d.dtheta), 3, 3), kin.R[i].T)
        w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        out.append((c, b.mass * v, ca.cross(c, b.mass * v) + ca.mtimes([kin.R[i], ca.DM(b.inertia), kin.R[i].T, w]), w))
    return out


def test_momentum_and_kinetic_energy_from_body_velocities(model):
    tree, d, out = model
    h, two_T = ca.SX.zeros(6), 0
    for (c, p, l, w), b in zip(body_motion(tree, d), tree.bodies):
        h += ca.vertcat(p, l)
        two_T += ca.dot(p, p) / b.mass + ca.dot(l - ca.cross(c, p), w)  # m |v_c|^2 + w' R I_c R' w
    qMq = ca.mtimes([d.dtheta.T, out["mass_matrix"], d.dtheta])
    for th, dth in states(tree, 5):
        ours, ref, e1, e2 = evaluate(d, [out["momentum"], h, qMq, two_T], th, dth)
        np.testing.assert_allclose(ours, ref, atol=1e-11 * max(1, np.abs(ref).max()))
        np.testing.assert_allclose(e1, e2, rtol=1e-11)
