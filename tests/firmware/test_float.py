"""`ifpc derive --real float`: single-precision C with no promotion to double, loadable from Python,
within the documented per-term error budget (FLOAT_BUDGET, docs/float.md) of Pinocchio in double."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from ifpc.verify.checks import FLOAT_BUDGET, check_mujoco, check_pinocchio, float_budget, folder_config, verify_folder

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-Wconversion", "-Wfloat-conversion"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]


def folder_of(real, robot, repo, float_folder):
    return repo / "generated" / robot if real == "double" else float_folder(robot)


def test_both_compilers_available():
    assert COMPILERS == ["gcc", "clang"], f"found only {COMPILERS}: install clang (scripts/setup.sh does)"


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("cc", COMPILERS)
def test_strict_warnings_compile_clean(cc, real, robot, repo, float_folder):
    folder = folder_of(real, robot, repo, float_folder)
    srcs = sorted((folder / "src").glob("*.c"))
    assert srcs
    for src in srcs:
        res = subprocess.run([cc, *STRICT, "-fsyntax-only", f"-I{folder / 'include'}", str(src)],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"{cc} {src.name}:\n{res.stderr[:3000]}"


def test_float_code_spells_everything_in_float(robot, float_folder):
    folder = float_folder(robot)
    files = sorted((folder / "src").glob("*.c")) + [folder / "include" / f"{robot}.h"]
    for path in files:
        code = re.sub(r"/\*.*?\*/", " ", path.read_text(), flags=re.S)
        code = re.sub(r'"(\\.|[^"\\])*"', '""', code)
        assert not re.search(r"\bdouble\b", code), path.name
        # every floating literal carries the f suffix
        bare = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[+-]?\d+)?|\d+e[+-]?\d+)(?![\w.])", code)
        assert not bare, (path.name, bare[:5])
        # only the float spellings of math.h functions
        calls = set(re.findall(r"\b(sin|cos|tan|sqrt|exp|log|pow|fabs|atan2|asin|acos|atan|floor|ceil|fmin|fmax)\s*\(", code))
        assert not calls, (path.name, calls)
    manifest = (folder / "MANIFEST.json").read_text()
    assert '"real": "float"' in manifest


def test_float_folder_loads_and_tracks_the_double_build(robot, compiled, float_folder):
    from ifpc.runtime import load

    m32, m64 = load(float_folder(robot)), compiled(robot)
    assert (m32.real, m64.real) == ("float", "double")
    rng = np.random.default_rng(1)
    th, dth = rng.uniform(-1, 1, m32.nj), rng.normal(size=m32.nj)
    d21 = m32.d21(th)
    assert d21.dtype == np.float64 and d21.shape == (m32.nt, m32.nj)
    # the float result is the double one to float rounding, not bit-identical
    assert 0 < np.abs(d21 - m64.d21(th)).max() <= float_budget("d21") * np.abs(m64.d21(th)).max()
    t32, t64 = m32.terms(th, dth), m64.terms(th, dth)
    assert set(t32) == set(t64)
    for k in t32:
        assert t32[k].dtype == np.float64 and t32[k].shape == t64[k].shape
        scale = max(np.abs(t64[k]).max(), 1e-300)
        assert np.abs(t32[k] - t64[k]).max() <= 5e-5 * scale, k


def test_budget_names_every_term(robot, compiled, repo):
    _, config = folder_config(repo / "generated" / robot)
    rep = check_pinocchio(compiled(robot), config, states=1, seed=0, tol=1e-10)
    for name in rep.errors:
        assert float_budget(name) in FLOAT_BUDGET.values()
    with pytest.raises(KeyError):
        float_budget("no_such_term")


@pytest.mark.reference
def test_float_build_within_budget_of_pinocchio(robot, float_folder):
    from ifpc.runtime import load

    folder = float_folder(robot)
    _, config = folder_config(folder)
    rep = check_pinocchio(load(folder), config, states=50, seed=11, tol=1e-10, budget=True)
    print(rep.table())
    assert not rep.problems
    for name, err in rep.errors.items():
        assert err.rel <= float_budget(name), f"{name}: rel error {err.rel:.3e} > budget {float_budget(name):.0e}"
    # float rounding is really there: the float build is not secretly double
    assert rep.errors["d21"].rel > 1e-9
    mj = check_mujoco(load(folder), config, states=5, seed=2, budget=True)
    assert mj.ok, mj.table()


@pytest.mark.reference
def test_verify_reports_float_budget(robot, float_folder, capsys):
    assert verify_folder(float_folder(robot), states=10, mujoco_states=3) == 0
    out = capsys.readouterr().out
    assert "float build" in out and "budget" in out and "PASS" in out
    assert "d21" in out and "5e-05" in out and "1e-05" in out


@pytest.mark.reference
def test_float_verify_fails_past_budget(float_folder, capsys, monkeypatch):
    from ifpc.runtime import load

    folder = float_folder("hrp2_sagittal")
    model = load(folder)
    real_com = type(model).com
    monkeypatch.setattr(type(model), "com", lambda self, th: real_com(self, th) * (1 + 1e-4))
    assert verify_folder(folder, states=5, mujoco=False) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "com" in out
