"""The package as a user gets it: build the wheel, install it into a new virtualenv, and run the
commands from an empty folder, far from the checkout (no generated/, robots/ or runtime/ around).

Slow (a fresh virtualenv with every dependency, from pip's cache: about a minute).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def _run(cmd, cwd, **kw):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} exited {res.returncode}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


def _source_tree(dest: Path) -> Path:
    """The files of the checkout a clean clone would have (plus new, not ignored ones), copied to dest:
    a build in place would reuse setuptools' build/ folder, where deleted modules linger."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True,
                            check=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    src = _source_tree(tmp / "src")
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", tmp / "dist", src], tmp)
    wheels = list((tmp / "dist").glob("ifpc-*.whl"))
    assert len(wheels) == 1, wheels
    assert "warning" not in (built.stdout + built.stderr).lower(), built.stdout + built.stderr
    _run([sys.executable, "-m", "venv", tmp / "venv"], tmp)
    py = tmp / "venv" / "bin" / "python"
    installed = _run([py, "-m", "pip", "install", "-q", "--disable-pip-version-check", wheels[0]], tmp)
    assert "warning" not in installed.stderr.lower(), installed.stderr
    return tmp / "venv" / "bin"


def test_wheel_ships_the_bundled_robots(venv, tmp_path):
    # the installed package, not the checkout, and its data beside it
    res = _run([venv / "python", "-c", "import ifpc, ifpc.bundled as b; print(ifpc.__file__); "
                "print(b.data_root()); print(sorted(p.name for p in (b.data_root() / 'generated').iterdir()))"], tmp_path)
    pkg, root, folders = res.stdout.splitlines()
    assert Path(pkg).is_relative_to(venv.parent) and Path(root).is_relative_to(venv.parent), res.stdout
    assert "hrp2_sagittal" in folders and "talos_rf" in folders


def test_commands_from_an_empty_folder(venv, tmp_path):
    empty = tmp_path / "work"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    ifpc = venv / "ifpc"
    res = _run([ifpc, "check-motion", "paper"], empty, env=env)
    assert res.stdout.rstrip().endswith("feasible") and "infeasible" not in res.stdout
    _run([ifpc, "sim", "paper", "--out", "paper", "--duration", "1", "--quiet"], empty, env=env)
    metrics = json.loads((empty / "paper" / "metrics.json").read_text())
    assert metrics["fell"] is False
    res = _run([ifpc, "derive", "talos", "--out", "talos_out"], empty, env=env)
    assert (empty / "talos_out" / "include" / "talos_rf.h").is_file()
    res = _run([ifpc, "verify", "talos_out", "--states", "10"], empty, env=env)
    assert "talos_rf: PASS" in res.stdout
    res = _run([ifpc, "verify", "hrp2_sagittal", "--states", "10", "--no-mujoco"], empty, env=env)
    assert "hrp2_sagittal: PASS" in res.stdout
    assert sorted(p.name for p in empty.iterdir()) == ["paper", "talos_out", "talos_out_second"]
