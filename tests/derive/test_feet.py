"""The feet of a config: the sole from the support link's collision geometry when [sole] is absent,
the second foot and its (mirrored) sole, and extremity offsets, checked against independent data
(the configured soles, Pinocchio frames) and through `ifpc verify`."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from ifpc import bundled
from ifpc.cli import main
from ifpc.derive.config import load_config
from ifpc.derive.model import build_tree
from ifpc.derive.sole import sole_from_geometry
from ifpc.manifest import Manifest
from ifpc.runtime import load
from ifpc.verify.checks import verify_folder

HRP2_XML = Path(bundled.config_path("hrp2_sagittal")).parent / "hrp2_sagittal.xml"


def _config(tmp_path: Path, text: str) -> Path:
    (tmp_path / "robot.toml").write_text(text)
    return tmp_path / "robot.toml"


def test_sole_of_the_hrp2_box_equals_its_configured_sole():
    """The sagittal model's sole box (size 0.12 x 0.0685, centred 1.5 cm ahead of RF) is its [sole]."""
    cfg = load_config(bundled.config_path("hrp2_sagittal"))
    sole, why = sole_from_geometry(cfg)
    assert why == ""
    assert np.allclose([sole.x_front, sole.x_back, sole.y_left, sole.y_right],
                       [cfg.sole.x_front, cfg.sole.x_back, cfg.sole.y_left, cfg.sole.y_right], atol=1e-12)


def test_sole_of_the_talos_ankle_mesh_is_close_to_the_box_model():
    """Talos' collision mesh (ankle_X_collision.stl) against the 0.21 x 0.13 m box of
    talos_reduced_box.urdf that the bundled [sole] copies: within 1 cm on every edge."""
    cfg = load_config(bundled.config_path("talos"))
    sole, why = sole_from_geometry(cfg)
    assert why == "" and sole is not None
    for k in ("x_front", "x_back", "y_left", "y_right"):
        assert abs(getattr(sole, k) - getattr(cfg.sole, k)) < 0.01, (k, sole, cfg.sole)


def test_no_geometry_no_sole(tmp_path):
    xml = HRP2_XML.read_text().replace('<geom name="sole" type="box" size="0.12 0.0685 0.01" pos="0.015 0 -0.095" contype="1" conaffinity="1" mass="0"/>', "")
    (tmp_path / "m.xml").write_text(xml)
    cfg = load_config(_config(tmp_path, 'name = "b"\nmodel = "m.xml"\nsupport_frame = "RF"\nbase_frame = "waist"\nplanar = true\n'))
    sole, why = sole_from_geometry(cfg)
    assert sole is None and "no collision geometry" in why
    tree = build_tree(cfg)
    assert tree.stance.sole is None and tree.stance.sole_source.startswith("none: ")


def test_mirrored_sole():
    s = load_config(bundled.config_path("hrp2_sagittal")).sole
    m = s.mirrored()
    assert (m.x_front, m.x_back, m.y_left, m.y_right) == (s.x_front, s.x_back, -s.y_right, -s.y_left)


def test_second_foot_must_be_an_extremity(tmp_path, capfd):
    text = bundled.config_path("talos").read_text().replace('second_foot = "left_foot"', 'second_foot = "left_knee"')
    code = main(["derive", str(_config(tmp_path, text)), "--out", str(tmp_path / "out")])
    err = capfd.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "key 'second_foot': no extremity 'left_knee' (have: right_hand, left_hand, left_foot)" in err
    assert not (tmp_path / "out").exists()


def test_second_sole_needs_a_second_foot(tmp_path, capfd):
    text = bundled.config_path("hrp2_sagittal").read_text().replace('model = "hrp2_sagittal.xml"', f'model = "{HRP2_XML}"')
    text += "[second_sole]\nx_front = 0.1\nx_back = -0.1\ny_left = 0.05\ny_right = -0.05\n"
    code = main(["derive", str(_config(tmp_path, text)), "--out", str(tmp_path / "out")])
    assert code == 2 and "key 'second_sole': needs 'second_foot'" in capfd.readouterr().err


@pytest.mark.reference
def test_offsets_and_geometric_soles_verify(tmp_path):
    """Talos without [sole], with a second foot and offset extremity points: the folder verifies
    against Pinocchio (frames moved by the same offsets) and MuJoCo, the manifest carries the
    geometric sole, the mirrored second sole and the offsets, and an offset moves the extremity
    point by R offset exactly."""
    text = bundled.config_path("talos").read_text()
    head, _, rest = text.partition("[sole]")
    rest = rest[rest.index("[posture]"):]
    text = (head + rest).replace(  # the bundled config names its second_foot
        'frame = "gripper_right_base_link"', 'frame = "gripper_right_base_link"\noffset = [0.01, -0.02, 0.15]')
    text = text.replace('frame = "left_sole_link"', 'frame = "left_sole_link"\noffset = [0.0, 0.0, 0.0]')
    cfg_path = _config(tmp_path, text)
    assert main(["derive", str(cfg_path), "--out", str(tmp_path / "gen")]) == 0
    m = Manifest.load(tmp_path / "gen")
    geo, _ = sole_from_geometry(load_config(cfg_path))
    assert m.robot.sole == geo and m.robot.second_foot == "left_foot" and m.robot.second_sole == geo.mirrored()
    assert m.robot.extremity("right_hand").offset == (0.01, -0.02, 0.15)
    header = (tmp_path / "gen" / "include" / "talos_rf.h").read_text()
    assert "#define TALOS_RF_SECOND_FOOT 2" in header and "collision geometry of the support link" in header
    buf = io.StringIO()
    assert verify_folder(tmp_path / "gen", states=30, out=buf) == 0, buf.getvalue()
    # the offset moves the point by R offset: against the bundled (offset-free) folder
    ours, plain = load(tmp_path / "gen"), load(bundled.generated_folder("talos"))
    rng = np.random.default_rng(2)
    th, dth = 0.3 * rng.standard_normal(ours.nj), rng.standard_normal(ours.nj)
    a, b = ours.extremity("right_hand", th, dth), plain.extremity("right_hand", th, dth)
    assert np.allclose(a.pose[:3, 3], b.pose[:3, 3] + b.pose[:3, :3] @ [0.01, -0.02, 0.15], atol=1e-12)
