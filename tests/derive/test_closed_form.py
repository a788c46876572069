"""A closed-form case: a rigid pendulum standing on a fixed foot (inverted pendulum), derived in 3D and in the plane."""

from __future__ import annotations

import textwrap

import casadi as ca
import numpy as np
import pytest

from ifpc.derive.config import load_config
from ifpc.derive.model import build_tree
from ifpc.conventions import G0
from ifpc.derive.specs import build_terms

M, L, IYY = 3.0, 0.7, 0.05

XML = f"""<mujoco model="pendulum"><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="foot"><inertial pos="0 0 0.02" mass="1.0" diaginertia="0.01 0.01 0.01"/><site name="RF" pos="0 0 0"/>
<body name="rod" pos="0 0 0.1"><joint name="ankle" type="hinge" axis="0 1 0"/>
<inertial pos="0 0 {L}" mass="{M}" diaginertia="0.02 {IYY} 0.02"/><site name="tip" pos="0 0 {2 * L}"/></body>
</body></worldbody></mujoco>"""


@pytest.fixture(scope="module", params=[False, True], ids=["3d", "planar"])
def pendulum(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pendulum")
    (tmp / "p.xml").write_text(XML)
    (tmp / "p.toml").write_text(textwrap.dedent(f"""
        name = "pend"
        model = "p.xml"
        support_frame = "RF"
        base_frame = "foot"
        planar = {str(request.param).lower()}
        [[extremity]]
        name = "tip"
        frame = "tip"
    """))
    tree = build_tree(load_config(tmp / "p.toml"))
    d = build_terms(tree, request.param)
    f = {}
    for term in d.terms:
        fn = ca.Function(term.name, [d.theta, d.dtheta], [o.expr for o in term.outputs])
        f[term.name] = lambda th, dth, fn=fn: [np.array(v).squeeze() for v in fn.call([[th], [dth]])]
    return request.param, f


def test_closed_form(pendulum):
    planar, f = pendulum
    rows = [0, 2, 4] if planar else list(range(6))
    for q, dq, ddq in [(0.3, 0.8, -1.1), (-1.2, -0.4, 2.0), (0.0, 1.5, 0.0)]:
        s, c = np.sin(q), np.cos(q)
        h = 0.1 + L  # height of the rod's CoM above RF when upright
        # rod CoM: (h sin q, 0, 0.1 + L cos q) ... rotation about +y through (0, 0, 0.1)
        rc = np.array([L * s, 0.0, 0.1 + L * c])
        rG = (M * rc + 1.0 * np.array([0, 0, 0.02])) / (M + 1.0)
        assert np.allclose(f["com"](q, dq)[0], rG, atol=1e-14)
        Iq = M * L**2 + IYY                       # D11 about the ankle
        assert f["mass_matrix"](q, dq)[0] == pytest.approx(Iq, rel=1e-14)
        assert f["gravity"](q, dq)[0] == pytest.approx(-M * G0 * L * s, rel=1e-13, abs=1e-13)
        assert f["bias"](q, dq)[0] == pytest.approx(0.0, abs=1e-13)
        # Momentum about RF: linear M d(rc)/dt, angular_y = (rc x M v)_y + IYY dq
        v = np.array([L * c * dq, 0.0, -L * s * dq])
        ang = np.cross(rc, M * v) + np.array([0, IYY * dq, 0])
        h6 = np.concatenate([M * v, ang])
        assert np.allclose(f["momentum"](q, dq)[0], h6[rows], atol=1e-13)
        # Q_RF = dh/dt + g2 with dh/dt at ddq from the closed form
        a = np.array([L * (c * ddq - s * dq**2), 0.0, -L * (s * ddq + c * dq**2)])
        dang = np.cross(rc, M * a) + np.array([0, IYY * ddq, 0])
        g2 = np.concatenate([[0, 0, (M + 1) * G0], np.cross(rG, [0, 0, (M + 1) * G0])])
        q_rf = np.concatenate([M * a, dang]) + g2
        d21 = np.atleast_1d(f["d21"](q, dq)[0])
        ours = d21 * ddq + f["vc2"](q, dq)[0] + f["g2"](q, dq)[0]
        assert np.allclose(ours, q_rf[rows], atol=1e-12)
        # tip relative to the base (foot): position (0.1 + 2L) rotated
        pose, jac, acc = f["extremity_tip"](q, dq)
        assert np.allclose(pose[:3, 3], [2 * L * s, 0, 0.1 + 2 * L * c], atol=1e-14)
        tip_v = np.array([2 * L * c, 0, -2 * L * s, 0, 1, 0])
        assert np.allclose(np.atleast_1d(jac).ravel(), tip_v[rows], atol=1e-14)
        tip_a = np.array([-2 * L * s * dq**2, 0, -2 * L * c * dq**2, 0, 0, 0])
        assert np.allclose(acc, tip_a[rows], atol=1e-13)
