"""The SymPy backend (Euler-Lagrange, issue 3) against the CasADi backend, Pinocchio and the paper's identities.

Sections follow the backend's modules: the terms (`terms`, against CasADi and `ifpc verify`),
the Euler-Lagrange blocks (`lagrange`, eqs. 12-15), the document (`latex`), the bounds
(`terms`, `kinematics`) and the C printer (`printer`).
"""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
import sympy as sp
from bundled import REPO, ROBOTS

from ifpc.cli import main
from ifpc.conventions import G0
from ifpc.derive import sympy_backend
from ifpc.derive.codegen import write_folder
from ifpc.derive.config import ConfigError, load_config
from ifpc.derive.emit import DOUBLE, FLOAT, Target
from ifpc.derive.model import build_tree, check_planar
from ifpc.derive.pipeline import derive
from ifpc.derive.sympy_backend import kinematics, lagrange, latex, printer, terms, trig
from ifpc.runtime import load
from ifpc.verify.checks import verify_folder

PLANAR = {
    "hrp2_sagittal": ROBOTS["hrp2_sagittal"],
    "planar_4link": REPO / "tests" / "data" / "planar_4link.toml",
    "planar_slide": REPO / "tests" / "data" / "planar_slide.toml",  # slides, -y hinges, rotated placements
}
DOC = REPO / "docs" / "sagittal_model.md"
N_STATES = 200
TOL = 1e-12


def momentum_direct(lag: lagrange.Lagrangian) -> sp.Matrix:
    """h_S from the bodies: (sum m v_c (x, z) ; sum (r_c x m v_c)_y + I_yy w), exact, at xi = 0."""
    def rate(f):
        return sp.Add(*[sp.diff(f, a) * da for a, da in zip(lag.theta, lag.dtheta)])

    px = pz = L = sp.S.Zero
    for b in lag.bodies:
        vx, vz, w = rate(b.com[0]), rate(b.com[2]), rate(b.alpha)
        px += b.mass * vx
        pz += b.mass * vz
        L += b.mass * (b.com[2] * vx - b.com[0] * vz) + b.iyy * w   # (r x v)_y = r_z v_x - r_x v_z
    return sp.Matrix([trig.trig_reduce(px), trig.trig_reduce(pz), trig.trig_reduce(L)])


@pytest.fixture(scope="module", params=sorted(PLANAR))
def pair(request, tmp_path_factory):
    """Both backends of one planar model: derived, written to a temporary folder and compiled."""
    name = request.param
    tmp = tmp_path_factory.mktemp(name)
    out = {"name": name}
    for backend in ("casadi", "sympy"):
        doc = DOC if (backend == "sympy" and name == "hrp2_sagittal") else None
        res = derive(PLANAR[name], out=tmp / backend, backend=backend, latex=doc)
        write_folder(res.files, res.dest)
        out[backend] = res
        out[f"{backend}_model"] = load(res.dest)
    return out


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300)) if a.size else 0.0


def test_backends_agree_on_every_term(pair):
    """Every C function and every field of <prefix>_terms, 200 random states, 1e-12 relative (norm-wise)."""
    ca_m, sy_m = pair["casadi_model"], pair["sympy_model"]
    assert sy_m.manifest.backend == "sympy" and ca_m.manifest.backend == "casadi"
    assert [f.name for f in sy_m.manifest.functions] == [f.name for f in ca_m.manifest.functions]
    rng = np.random.default_rng(3)
    worst: dict[str, float] = {}
    for _ in range(N_STATES):
        th = rng.uniform(-np.pi, np.pi, ca_m.nj)
        dth = rng.uniform(-4.0, 4.0, ca_m.nj)
        a, b = ca_m.terms(th, dth), sy_m.terms(th, dth)
        pairs = [(f"terms.{k}", a[k], b[k]) for k in a]
        for f in ca_m.manifest.functions:
            args = [th, dth][:len(f.inputs)]
            a, b = ca_m.call(f.name, *args), sy_m.call(f.name, *args)
            pairs += [(f"{f.name}.{o.name}", x, y) for o, x, y in zip(f.outputs, a, b)]
            for key, x, y in pairs:
                worst[key] = max(worst.get(key, 0.0), _rel(x, y))
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, f"{pair['name']}: backends differ: {bad}"
    assert len(worst) >= 13


def test_sympy_folder_passes_verify(pair):
    """`ifpc verify` (Pinocchio on 200 states, MuJoCo) on the SymPy folder, unchanged."""
    buf = io.StringIO()
    assert verify_folder(pair["sympy"].dest, states=N_STATES, out=buf) == 0, buf.getvalue()
    assert "PASS" in buf.getvalue()


def _lagrangian(pair) -> lagrange.Lagrangian:
    lag = pair["sympy"].derived.source
    assert isinstance(lag, lagrange.Lagrangian)
    return lag


def test_g2_is_minus_gravity_wrench(pair):
    """Text after eq. 19: g2 of the Lagrangian is -Q^g_RF of eq. 2, exactly.

    Q^g = (m_T g ; r_G x m_T g) with g = -g0 e_z, so -Q^g = (m_T g0 e_z ; r_G x m_T g0 e_z);
    in the rows (x, z, pitch), with (r x e_z)_y = -x: (0, m_T g0, -m_T g0 x_G).
    """
    lag = _lagrangian(pair)
    r_G = lagrange.com_exact(lag)
    mg = lag.mass * kinematics.exact(G0)
    e_z = sp.Matrix([0, 0, 1])
    wrench = sp.Matrix.vstack(mg * e_z, r_G.cross(mg * e_z))  # -Q^g, 6 rows (x y z rx ry rz)
    expected = wrench[[0, 2, 4], :]
    assert sp.expand(expected[2] + mg * r_G[0]) == 0
    assert (lag.blocks["g2"] - expected).expand() == sp.zeros(3, 1)


def test_momentum_is_d21_dtheta_and_the_bodies_momentum(pair):
    """h_S = D21 dtheta equals (sum m v_c ; sum (r_c x m v_c)_y + I_yy w) from the bodies, exactly."""
    lag = _lagrangian(pair)
    direct = momentum_direct(lag)
    via_d21 = lag.blocks["D21"] * lag.dtheta
    assert (direct - via_d21).applyfunc(trig.trig_reduce) == sp.zeros(3, 1)


def test_extended_model_structure(pair):
    """D is symmetric; D22 is the composite inertia at RF; g1, g2 hold no rates; vC is quadratic in them."""
    lag = _lagrangian(pair)
    n = lag.n
    assert (lag.D - lag.D.T).expand() == sp.zeros(n + 3, n + 3)
    r_G = lagrange.com_exact(lag)
    m = lag.mass
    D22 = lag.blocks["D22"].applyfunc(trig.trig_reduce)
    assert D22[0, 0] == m and D22[1, 1] == m and D22[0, 1] == 0
    assert sp.expand(D22[0, 2] - m * r_G[2]) == 0 and sp.expand(D22[1, 2] + m * r_G[0]) == 0
    rates = set(lag.dtheta)
    assert not (lag.g.free_symbols & rates)
    s = sp.Symbol("s")
    scaled = lag.vC.xreplace({d: s * d for d in lag.dtheta})
    assert (scaled - s ** 2 * lag.vC).applyfunc(sp.expand) == sp.zeros(n + 3, 1)


def test_latex_doc_is_up_to_date(pair):
    """docs/sagittal_model.md is what `ifpc derive ... --backend sympy --latex docs/sagittal_model.md` writes."""
    if pair["name"] != "hrp2_sagittal":
        text = latex.latex_markdown(pair["sympy"].derived, pair["sympy"].tree, pair["sympy"].config)
        assert "D_{21}" in text and "vC_2" in text and "g_2" in text
        return
    path, text = pair["sympy"].latex
    assert path == DOC
    for needle in ("D_{21}[\\mathrm{pitch}, 5]", "vC_2[\\mathrm{x}]", "g_2[\\mathrm{z}] = 568.98", "`hip`", "`forearm`",
                   "ifpc derive robots/hrp2_sagittal/robot.toml --backend sympy --latex docs/sagittal_model.md"):
        assert needle in text
    assert DOC.is_file() and DOC.read_text(encoding="utf-8") == text, \
        "docs/sagittal_model.md is stale: run `ifpc derive robots/hrp2_sagittal/robot.toml --backend sympy --latex docs/sagittal_model.md`"


def test_non_planar_model_is_refused(tmp_path, capsys):
    code = main(["derive", str(ROBOTS["talos_rf"]), "--backend", "sympy", "--out", str(tmp_path / "t")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "planar" in err and "CasADi" in err
    assert not (tmp_path / "t").exists()


def test_latex_needs_sympy(tmp_path, capsys):
    assert main(["derive", str(PLANAR["planar_4link"]), "--out", str(tmp_path / "o"), "--latex", str(tmp_path / "m.md")]) == 2
    assert "--latex needs --backend sympy" in capsys.readouterr().err


@pytest.fixture(scope="module")
def four_link():
    config = load_config(PLANAR["planar_4link"])
    return config, build_tree(config)


def test_large_model_is_refused_naming_casadi(four_link):
    config, tree = four_link
    cost = terms.derivation_cost(tree)
    assert cost == 1 + 2 ** 4 + 3 ** 4 + 4 ** 4  # l2, l1, base, arm: 1 to 4 joints from the foot
    with pytest.raises(ConfigError, match=rf"4 joints, up to 4 from the support foot.*{cost} > 100\).*CasADi backend"):
        terms.build_terms_sympy(tree, config, max_cost=100)
    with pytest.raises(ConfigError, match=r"longer than its 0 s budget.*CasADi backend"):
        terms.build_terms_sympy(tree, config, budget=0.0)


def test_out_of_plane_joint_is_refused(four_link):
    config, tree = four_link
    bodies = list(tree.bodies)
    k = next(i for i, b in enumerate(bodies) if b.joint >= 0 and tree.joints[b.joint].name == "j4")
    bodies[k] = dataclasses.replace(bodies[k], axis=np.array([1.0, 0.0, 0.0]))
    bad = dataclasses.replace(tree, bodies=tuple(bodies))
    with pytest.raises(ConfigError, match=r"joint 'j4': hinge axis .* is not \+-y"):
        check_planar(bad, str(config.path))


def test_package_exports_what_the_pipeline_imports():
    """`ifpc.derive.sympy_backend` exports the three entry points codegen and pipeline import, nothing more."""
    assert sorted(sympy_backend.__all__) == ["build_terms_sympy", "emit_sympy", "latex_markdown"]
    assert sympy_backend.build_terms_sympy is terms.build_terms_sympy
    assert sympy_backend.emit_sympy is printer.emit_sympy
    assert sympy_backend.latex_markdown is latex.latex_markdown


def test_emit_spelling_and_op_count():
    """x*x for powers, the real type's literals and functions, honest op count, unused inputs voided."""
    th = sp.Matrix(sp.symbols("theta0:2"))
    dth = sp.Matrix(sp.symbols("dtheta0:2"))
    e = sp.Matrix([[sp.Float(0.5) * (th[0] + th[1]) ** 2 * sp.sin(th[0] - th[1]), 0]])
    body = printer.emit_sympy([th, dth], ["theta", "dtheta"], [e], [Target("y", 1, 2)], FLOAT)
    text = "\n".join(body.lines)
    assert "sinf(" in text and "0.5f" in text and "pow" not in text and "y[1] = 0.0f;" in text
    assert "(void)dtheta;" in body.lines
    # theta0 + theta1 (1), theta0 - theta1 (1), w * w (1), sin (1), two products (2)
    assert body.n_ops == 6
    body = printer.emit_sympy([th], ["theta"], [sp.Matrix([[-th[0] + th[1]]])], [Target("y", 1, 1)], DOUBLE)
    assert body.lines == ["y[0] = theta[1] - theta[0];"] and body.n_ops == 1
