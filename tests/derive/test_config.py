"""Robot config and model errors: one line naming the key or element, exit code 2, nothing written."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from ifpc.cli import main
from ifpc.derive.config import ConfigError, load_config
from ifpc.derive.model import build_tree

REPO = Path(__file__).resolve().parents[2]
HRP2_XML = REPO / "robots" / "hrp2_sagittal" / "hrp2_sagittal.xml"

GOOD = f"""
name = "bot"
model = "{HRP2_XML}"
support_frame = "RF"
base_frame = "waist"
planar = true
[[extremity]]
name = "hand"
frame = "hand"
"""


def write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def derive_fails(tmp_path: Path, text: str, capsys, *, model_xml: str | None = None) -> str:
    if model_xml is not None:
        (tmp_path / "model.xml").write_text(model_xml)
    cfg = write(tmp_path, text)
    out = tmp_path / "out"
    code = main(["derive", str(cfg), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert not out.exists(), "a failed derive must write nothing"
    assert len(err.splitlines()) == 1, err
    return err


def test_good_config_parses(tmp_path):
    cfg = load_config(write(tmp_path, GOOD))
    assert cfg.name == "bot" and cfg.planar and cfg.extremities[0].frame == "hand"
    assert cfg.support_offset == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace('name = "bot"', 'name = "2bot"'), "'name': '2bot' is not a valid C identifier"),
    (lambda t: t.replace('name = "bot"', 'name = "int"'), "not a valid C identifier"),
    (lambda t: 'colour = "red"\n' + t, "unknown key 'colour'"),
    (lambda t: t + 'colour = "red"\n', "key 'extremity[0].colour': unknown key"),
    (lambda t: t.replace('support_frame = "RF"', 'support_frame = "nope"'), "key 'support_frame': no frame 'nope'"),
    (lambda t: t.replace('base_frame = "waist"', 'base_frame = "ghost"'), "key 'base_frame': no frame 'ghost'"),
    (lambda t: t.replace('frame = "hand"', 'frame = "missing_site"'), "key 'extremity[0].frame': no frame 'missing_site'"),
    (lambda t: t.replace('frame = "hand"', 'frame = "shank"'), "passes through the support chain"),
    (lambda t: t.replace('frame = "hand"', 'frame = "waist"'), "rigidly attached to base"),
    (lambda t: t.replace(f'model = "{HRP2_XML}"', 'model = "nowhere.xml"'), "key 'model': file not found"),
    (lambda t: t.replace('support_frame = "RF"', ''), "missing key 'support_frame'"),
    (lambda t: 'locked = { elbw = 0.0 }\n' + t, "key 'locked.elbw': no joint 'elbw'"),
    (lambda t: 'support_offset = [0.0, 1.0]\n' + t, "key 'support_offset'"),
    (lambda t: t.replace("planar = true", 'planar = "yes"'), "key 'planar': expected true or false"),
    (lambda t: t.replace("planar = true", "planar = true\nplanar = false"), "invalid TOML"),
    (lambda t: t + '[sole]\nx_front = 0.1\nx_back = 0.05\ny_left = 0.05\ny_right = -0.05\n', "key 'sole'"),
])
def test_config_errors(tmp_path, capsys, edit, needle):
    err = derive_fails(tmp_path, edit(GOOD), capsys)
    assert err.startswith("ifpc: ")
    assert needle in err, err


MODEL_HEAD = """<mujoco model="m"><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="base" pos="0 0 1"><inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
<body name="leg" pos="0 0 -0.5"><joint name="j1" type="hinge" axis="0 1 0"/>
<inertial pos="0 0 -0.2" mass="{mass}" diaginertia="{inertia}"/><site name="RF" pos="0 0 -0.5"/></body>
<body name="arm" pos="0 0 0.2"><joint name="j2" type="{jtype}" axis="0 1 0"/>
<inertial pos="0 0 0.2" mass="1" diaginertia="0.01 0.01 0.01"/><site name="tip" pos="0 0 0.4"/></body>
</body></worldbody>{extra}</mujoco>"""

MODEL_CFG = """
name = "m"
model = "model.xml"
support_frame = "RF"
base_frame = "base"
[[extremity]]
name = "tip"
frame = "tip"
"""


def model_xml(mass="1", inertia="0.01 0.01 0.01", jtype="hinge", extra=""):
    return MODEL_HEAD.format(mass=mass, inertia=inertia, jtype=jtype, extra=extra)


@pytest.mark.parametrize("xml, needle", [
    (model_xml(mass="0"), "body 'leg': mass must be positive"),
    (model_xml(inertia="0.01 -0.01 0.01"), "body 'leg'"),
    (model_xml(jtype="ball"), "joint 'j2': unsupported joint type 'ball'"),
    (model_xml(extra='<equality><connect body1="leg" body2="arm" anchor="0 0 0"/></equality>'), "closed loops are not supported"),
    ("<mujoco><worldbody><body name='x'>", "invalid XML"),
])
def test_model_errors(tmp_path, capsys, xml, needle):
    err = derive_fails(tmp_path, MODEL_CFG, capsys, model_xml=xml)
    assert needle in err, err


def test_good_small_model_builds(tmp_path):
    (tmp_path / "model.xml").write_text(model_xml())
    tree = build_tree(load_config(write(tmp_path, MODEL_CFG)))
    assert tree.joint_names == ["j1", "j2"]
    assert tree.chains["tip"] and tree.mass == pytest.approx(3.0)


def test_urdf_closed_loop_is_refused(tmp_path, capsys):
    urdf = """<robot name="r">
      <link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="c"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="ab" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="bc" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="ac" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"""
    (tmp_path / "r.urdf").write_text(urdf)
    cfg = 'name = "r"\nmodel = "r.urdf"\nsupport_frame = "a"\nbase_frame = "b"\n'
    err = derive_fails(tmp_path, cfg, capsys)
    assert "link 'c': closed loop" in err, err


def test_config_error_type_is_value_error():
    assert issubclass(ConfigError, ValueError)
