"""The compiled generated C of each bundled folder (both supports) against Pinocchio (every term) and MuJoCo (mass, CoM, D11)."""

from __future__ import annotations

import pytest
from bundled import FOLDERS

from ifpc.verify.checks import check_mujoco, check_pinocchio, folder_config, verify_folder

pytestmark = pytest.mark.reference


@pytest.fixture(scope="session", params=sorted(FOLDERS))
def robot(request) -> str:
    """Every committed folder by its C prefix, those rooted at the second foot included (overrides conftest's)."""
    return request.param


def test_every_term_matches_pinocchio(robot, compiled, repo):
    _, config = folder_config(repo / "generated" / robot)
    rep = check_pinocchio(compiled(robot), config, states=200, seed=7, tol=1e-10)
    print(rep.table())
    assert not rep.problems
    for name, err in rep.errors.items():
        assert err.rel <= 1e-10, f"{name}: rel error {err.rel:.3e}"
        assert err.states >= 1


def test_mass_com_d11_momentum_match_mujoco(robot, compiled, repo):
    _, config = folder_config(repo / "generated" / robot)
    rep = check_mujoco(compiled(robot), config, states=10, seed=3)
    print(rep.table())
    assert set(rep.errors) == {"mass", "com", "mass_matrix", "momentum"}
    for name, err in rep.errors.items():
        assert err.rel <= 1e-9, f"{name}: rel error {err.rel:.3e}"


def test_verify_command_passes_and_detects_a_wrong_term(repo, compiled, capsys, monkeypatch):
    folder = repo / "generated" / "hrp2_sagittal"
    assert verify_folder(folder, states=20) == 0
    assert "PASS" in capsys.readouterr().out
    model = compiled("hrp2_sagittal")
    real_vc2 = type(model).vc2
    monkeypatch.setattr(type(model), "vc2", lambda self, th, dth: real_vc2(self, th, dth) * (1 + 1e-8))
    assert verify_folder(folder, states=5, mujoco=False) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "vc2" in out
