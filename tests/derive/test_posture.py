"""The solved standing posture (ifpc.derive.posture) of a config without [posture], checked on the
generated C it ends up in: both soles flat, side by side at the stance width, the CoM over the
middle of the feet, the knees bent, every other joint neutral."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ifpc import bundled
from ifpc.cli import main
from ifpc.derive.config import ConfigError, load_config
from ifpc.derive.model import build_tree
from ifpc.derive.posture import KNEE_DROP, neutral
from ifpc.manifest import Manifest
from ifpc.runtime import load


def _without_posture(tmp_path: Path, robot: str, extra: str = "") -> Path:
    src = bundled.config_path(robot)
    text = src.read_text()
    text = text[:text.index("[posture]")] + text[text.index("[[extremity]]"):]
    text = text.replace('model = "hrp2_sagittal.xml"', f'model = "{src.parent / "hrp2_sagittal.xml"}"')
    text = text.replace("planar = false\n", "planar = false\n" + extra)
    (tmp_path / "robot.toml").write_text(text)
    return tmp_path / "robot.toml"


def test_neutral():
    assert neutral(-1.0, 1.0) == 0.0
    assert neutral(0.2, 1.2) == pytest.approx(0.3)        # zero is below the range: lower limit + 10 %
    assert neutral(-2.0, -1.0) == pytest.approx(-1.1)
    assert neutral(-np.inf, np.inf) == 0.0


@pytest.mark.reference
def test_talos_stands_on_both_feet(tmp_path, capsys):
    cfg = _without_posture(tmp_path, "talos")  # the bundled config names its second_foot
    assert main(["derive", str(cfg), "--out", str(tmp_path / "gen")]) == 0
    printed = capsys.readouterr().out
    assert "solved the standing posture" in printed and "\n[posture]\n" in printed and "\nleg_right_4_joint = " in printed
    m = Manifest.load(tmp_path / "gen")
    gen = load(tmp_path / "gen")
    theta = np.array(m.robot.posture)
    zero = np.zeros_like(theta)
    B, _ = gen.base_pose(theta)                              # B in S
    L = B @ gen.extremity("left_foot", theta, zero).pose     # the second sole in S
    assert np.allclose(L[:3, :3], np.eye(3), atol=1e-8)      # flat, parallel to the support sole
    width = L[1, 3]
    assert 0.1 < width < 0.4 and abs(L[0, 3]) < 1e-8 and abs(L[2, 3]) < 1e-8
    com = gen.com(theta)
    sole = m.robot.sole
    assert np.allclose(com[:2], [(sole.x_front + sole.x_back) / 2, width / 2], atol=1e-8)  # over the middle of the feet
    knee = theta[gen.joint_names.index("leg_right_4_joint")]
    assert 0.3 < knee < 1.5                                   # bent, far from the straight knee
    for name in ("arm_left_1_joint", "head_1_joint", "torso_1_joint"):
        i = gen.joint_names.index(name)
        assert theta[i] == pytest.approx(neutral(m.robot.theta_min[i], m.robot.theta_max[i]))


def test_hip_lowered_by_the_knee_drop(tmp_path):
    """One foot (the sagittal model): the hip sits KNEE_DROP of the leg length below its straight height."""
    tree_straight = build_tree(load_config(bundled.config_path("hrp2_sagittal")))
    cfg = load_config(_without_posture(tmp_path, "hrp2_sagittal"))
    tree = build_tree(cfg)
    assert tree.stance.posture_solved and not tree_straight.stance.posture_solved
    p = tree.stance.posture
    # HRP-2-like leg: thigh 0.3, shank 0.3, ankle to sole 0.105 -> leg 0.705 m, straight hip height 0.705
    # hip height = 0.3 cos(hip) ... evaluated through the chain angles: h = 0.3 cos a1 + 0.3 cos(a1 + a2) + 0.105
    a = -p["ankle"]
    h = 0.105 + 0.3 * np.cos(a) + 0.3 * np.cos(a - p["knee"])
    assert h == pytest.approx(0.705 * (1 - KNEE_DROP), abs=1e-8)


def test_cannot_stand_is_one_line(tmp_path, capfd):
    """Knees that cannot bend (limits pinned at zero) cannot lower the hip: one line, exit 2."""
    xml = (Path(bundled.config_path("hrp2_sagittal")).parent / "hrp2_sagittal.xml").read_text()
    xml = xml.replace('range="0 2.6"', 'range="0 0.01"')
    (tmp_path / "m.xml").write_text(xml)
    cfg = _without_posture(tmp_path, "hrp2_sagittal")
    cfg.write_text(cfg.read_text().replace(str(Path(bundled.config_path("hrp2_sagittal")).parent / "hrp2_sagittal.xml"), "m.xml"))
    code = main(["derive", str(cfg), "--out", str(tmp_path / "out")])
    err = capfd.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "key 'posture'" in err, err
    with pytest.raises(ConfigError):
        build_tree(load_config(cfg))
