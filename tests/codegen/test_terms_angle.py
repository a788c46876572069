"""`<prefix>_terms_angle`: the combined terms of an angle-mode tick (the runtime built with IFPC_TORQUE=0).

It fills `<prefix>_terms_t` with what an angle-mode tick reads: every field bit for bit `<prefix>_terms`'
except bias, gravity and D11 in the rows and columns of the support chain S -> B, which are 0. It lives in
`src/<prefix>_terms.c` beside `<prefix>_terms` (the one file a runtime build links), is listed in
MANIFEST.json with its operation count and is what ifpc.h's IFPC_TERMS names when IFPC_TORQUE is 0.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from bundled import FOLDERS, REPO

from ifpc.derive.pipeline import _first, second_support
from ifpc.derive.specs import ANGLE_SKIPPED, support_joints
from ifpc.verify.checks import terms_struct

sys.path.insert(0, str(REPO / "benchmarks"))


@pytest.fixture(scope="module", params=sorted(FOLDERS))
def folder(request) -> str:
    return request.param


def _support(name: str) -> list[int]:
    config, tree = _first(FOLDERS[name], "casadi", None)
    if name.endswith("_second"):
        config, tree = second_support(config, tree)
    return support_joints(tree)


def test_angle_terms_equal_the_full_ones_where_written(folder, compiled):
    model = compiled(folder)
    support = _support(folder)
    keep = np.setdiff1d(np.arange(model.nj), support)
    rng = np.random.default_rng(11)
    for _ in range(20):
        th, dth = rng.uniform(-1.0, 1.0, model.nj), rng.uniform(-3.0, 3.0, model.nj)
        angle = terms_struct(model, model.call("terms_angle", th, dth)[0])
        full = model.terms(th, dth)
        assert list(angle) == list(full)
        for name in full:
            if name in ANGLE_SKIPPED:
                assert not np.any(angle[name]), name
            elif name == "mass_matrix":
                mm = angle[name]
                assert not np.any(mm[support, :]) and not np.any(mm[:, support])
                np.testing.assert_array_equal(mm[np.ix_(keep, keep)], full[name][np.ix_(keep, keep)])
            else:
                np.testing.assert_array_equal(angle[name], full[name], err_msg=name)


def test_angle_terms_in_the_terms_file_header_and_manifest(folder):
    base = REPO / "generated" / folder
    doc = json.loads((base / "MANIFEST.json").read_text())
    ops = {f["name"]: f["ops"] for f in doc["functions"]}
    assert 0 < ops["terms_angle"] < ops["terms"]
    header = (base / "include" / f"{folder}.h").read_text()
    decl = f"int {folder}_terms_angle(const double theta[{folder.upper()}_NJ], const double dtheta[{folder.upper()}_NJ], {folder}_terms_t *out);"
    assert decl in header
    support = ", ".join(map(str, _support(folder)))
    assert f"theta indices {{ {support} }}" in header       # the entries left 0, documented
    src = (base / "src" / f"{folder}_terms.c").read_text()
    assert f"int {folder}_terms_angle(" in src and f"int {folder}_terms(" in src
    assert not (base / "src" / f"{folder}_terms_angle.c").exists()


def test_ifpc_terms_names_the_angle_function_without_torques():
    import tick_benchmark

    folder = REPO / "generated" / "talos_rf"
    assert tick_benchmark.terms_function(folder) == "talos_rf_terms"
    assert tick_benchmark.terms_function(folder, extra=("-DIFPC_TORQUE=1",)) == "talos_rf_terms"
    assert tick_benchmark.terms_function(folder, extra=("-DIFPC_TORQUE=0",)) == "talos_rf_terms_angle"
