"""The generated C: C99 with only <math.h>, no allocation or mutable globals, clean under gcc, clang and g++;
long functions cut into parts (derive/emit.py) compute exactly what one function computes."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from bundled import FOLDERS

from ifpc.derive import emit
from ifpc.derive.codegen import write_folder
from ifpc.derive.pipeline import derive
from ifpc.derive.config import folder_config
from ifpc.runtime import load

WARN = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]


@pytest.fixture(scope="session", params=sorted(FOLDERS))
def robot(request) -> str:
    """Every committed folder by its C prefix, those rooted at the second foot included (overrides conftest's)."""
    return request.param


def sources(repo, robot):
    return sorted((repo / "generated" / robot / "src").glob("*.c"))


def test_both_compilers_available():
    assert COMPILERS == ["gcc", "clang"], f"found only {COMPILERS}: install clang (.ci/run does)"


@pytest.mark.parametrize("cc", COMPILERS)
def test_compiles_clean_c99(cc, robot, repo, tmp_path):
    folder = repo / "generated" / robot
    for src in sources(repo, robot):
        res = subprocess.run([cc, "-std=c99", *WARN, "-O0", "-fsyntax-only", f"-I{folder / 'include'}", str(src)],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


def test_header_compiles_as_cpp(robot, repo, tmp_path):
    folder = repo / "generated" / robot
    cpp = tmp_path / "use.cpp"
    cpp.write_text(f'#include "{robot}.h"\nint main() {{ {robot}_terms_t t; double th[{robot.upper()}_NJ] = {{0}};\n'
                   f'  return {robot}_terms(th, th, &t); }}\n')
    res = subprocess.run(["g++", "-std=c++17", *WARN, f"-I{folder / 'include'}", "-c", str(cpp), "-o", str(tmp_path / "use.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_only_math_h_no_malloc_no_mutable_globals(robot, repo):
    for src in sources(repo, robot) + [repo / "generated" / robot / "include" / f"{robot}.h"]:
        text = src.read_text()
        includes = re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", text)
        assert set(includes) <= {"math.h", f"{robot}.h"}, (src.name, includes)
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), src.name
        # file-scope declarations: only the function definitions (no static or global data)
        file_scope = [l for l in text.splitlines() if l and not l.startswith((" ", "\t", "#", "/*", " *", "}", "{"))]
        for line in file_scope:
            assert line.startswith(("int ", "typedef ", "extern ")) or line.startswith(f"}} {robot}"), (src.name, line)


def test_combined_terms_equal_single_terms(robot, compiled):
    model = compiled(robot)
    rng = np.random.default_rng(5)
    for _ in range(20):
        th, dth = rng.uniform(-1, 1, model.nj), rng.normal(size=model.nj)
        t = model.terms(th, dth)
        np.testing.assert_array_equal(t["com"], model.com(th))
        np.testing.assert_allclose(t["d21"].ravel(), model.d21(th).ravel(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(t["mass_matrix"].ravel(), model.mass_matrix(th).ravel(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(t["vc2"], model.vc2(th, dth), rtol=0, atol=1e-11)
        np.testing.assert_allclose(t["bias"], model.bias(th, dth), rtol=0, atol=1e-11)
        np.testing.assert_allclose(t["gravity"], model.gravity(th), rtol=0, atol=1e-11)
        np.testing.assert_allclose(t["g2"], model.g2(th), rtol=0, atol=1e-11)
        np.testing.assert_allclose(t["momentum"], model.momentum(th, dth), rtol=0, atol=1e-11)
        pose, jac = model.base_pose(th)
        np.testing.assert_allclose(t["base_pose"].ravel(), pose.ravel(), atol=1e-14)
        for e, name in enumerate(model.extremity_names):
            ext = model.extremity(name, th, dth)
            nt, nj = model.nt, model.nj
            full = t["ext_jac"].reshape(-1, nt, nj)[e]
            np.testing.assert_allclose(full[:, ext.joints], ext.jac, atol=1e-14)
            others = [j for j in range(nj) if j not in ext.joints]
            assert np.all(full[:, others] == 0)
            np.testing.assert_allclose(t["ext_pose"].reshape(-1, 4, 4)[e], ext.pose, atol=1e-14)
            np.testing.assert_allclose(t["ext_jdot_dtheta"].reshape(-1, nt)[e], ext.jdot_dtheta, atol=1e-12)


def test_generated_cmakelists_builds_a_static_library(repo, tmp_path):
    """The folder's CMakeLists.txt: the static library a firmware project gets with add_subdirectory."""
    assert shutil.which("cmake"), "cmake not found (scripts/setup.sh installs it)"
    folder = repo / "generated" / "hrp2_sagittal"
    app = tmp_path / "app"
    app.mkdir()
    (app / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
        f'add_subdirectory("{folder}" "${{CMAKE_CURRENT_BINARY_DIR}}/model")\n'
        "add_executable(app main.c)\ntarget_link_libraries(app PRIVATE hrp2_sagittal)\n")
    (app / "main.c").write_text(
        '#include "hrp2_sagittal.h"\n#include <stdio.h>\n'
        "int main(void) { double th[HRP2_SAGITTAL_NJ] = HRP2_SAGITTAL_POSTURE, z[HRP2_SAGITTAL_NJ] = {0};\n"
        "  hrp2_sagittal_terms_t t; hrp2_sagittal_terms(th, z, &t); printf(\"%.17g\\n\", t.com[2]); return 0; }\n")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(app), "-B", str(build), "-DCMAKE_C_FLAGS=-Wall -Wextra -Werror -pedantic"],
                ["cmake", "--build", str(build)]):
        res = subprocess.run(cmd, capture_output=True, text=True)
        assert res.returncode == 0, res.stdout + res.stderr
    out = subprocess.run([str(build / "app")], capture_output=True, text=True, check=True).stdout
    model = load(folder)
    # the posture macro, read back through the Python binding of the same folder
    _, config = folder_config(folder)
    posture = np.array([config.posture.get(n, 0.0) for n in model.joint_names])
    assert float(out) == model.com(posture)[2]


def test_parts_equal_one_function(repo, tmp_path, monkeypatch):
    """The same folder with tiny parts (many values through the work array) and a zeroed struct, and
    with one function per term writing every zero: bit-identical outputs (the same operations on the
    same values, only printed apart)."""
    config = repo / "robots" / "hrp2_sagittal" / "robot.toml"
    models = {}
    for label, part_ops, split_above, zero_fill_min in (("parts", 7, 0, 1), ("whole", 10**9, 10**9, 10**9)):
        monkeypatch.setattr(emit, "PART_OPS", part_ops)
        monkeypatch.setattr(emit, "SPLIT_ABOVE", split_above)
        monkeypatch.setattr(emit, "ZERO_FILL_MIN", zero_fill_min)
        write_folder(derive(config, out=tmp_path / label / "hrp2_sagittal").files, tmp_path / label / "hrp2_sagittal")
        models[label] = load(tmp_path / label / "hrp2_sagittal")
    text = (tmp_path / "parts" / "hrp2_sagittal" / "src" / "hrp2_sagittal_terms.c").read_text()
    assert len(re.findall(r"^int hrp2_sagittal_terms_part\d+\(.*\)$", text, re.M)) > 20 and "*out = zero;" in text
    whole = (tmp_path / "whole" / "hrp2_sagittal" / "src" / "hrp2_sagittal_terms.c").read_text()
    assert "work[" not in whole and "*out = zero;" not in whole
    rng = np.random.default_rng(11)
    a, b = models["parts"], models["whole"]
    for _ in range(10):
        th, dth = rng.uniform(-2, 2, a.nj), rng.normal(size=a.nj)
        for (name, x), y in zip(a.terms(th, dth).items(), b.terms(th, dth).values()):
            np.testing.assert_array_equal(x, y, err_msg=name)
        np.testing.assert_array_equal(a.mass_matrix(th), b.mass_matrix(th))
        np.testing.assert_array_equal(a.bias(th, dth), b.bias(th, dth))
