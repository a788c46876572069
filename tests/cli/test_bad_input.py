"""Hostile input to the `ifpc` command: every case is one line on stderr naming what is wrong and
where, exit code 2, and nothing written (issue: faults). Captured at the file-descriptor level
(capfd), so chatter that a C++ parser prints past Python shows up as a failure."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ifpc.cli import main

REPO = Path(__file__).resolve().parents[2]
HRP2_XML = REPO / "robots" / "hrp2_sagittal" / "hrp2_sagittal.xml"

GOOD = """\
name = "bot"
model = "model.xml"
support_frame = "RF"
base_frame = "waist"
planar = true
[[extremity]]
name = "hand"
frame = "hand"
"""


def _one_line_exit_2(capfd, argv) -> str:
    code = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ifpc: "), err
    return lines[0]


def _derive_fails(tmp_path, capfd, config: str, model: str | bytes | None = None) -> str:
    xml = HRP2_XML.read_text() if model is None else model
    (tmp_path / "model.xml").write_bytes(xml if isinstance(xml, bytes) else xml.encode())
    (tmp_path / "robot.toml").write_text(config)
    out = tmp_path / "out"
    err = _one_line_exit_2(capfd, ["derive", tmp_path / "robot.toml", "--out", out])
    assert not out.exists(), "a refused derive must write nothing"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")], "no temporary folder left behind"
    return err




# -- the config: numbers -----------------------------------------------------------------
@pytest.mark.parametrize("edit, needle", [
    ('support_frame = "RF"\nsupport_offset = [nan, 0.0, 0.0]', "key 'support_offset': expected a finite number, got nan"),
    ('support_frame = "RF"\nsupport_offset = [0.0, inf, 0.0]', "key 'support_offset': expected a finite number, got inf"),
    ('support_frame = "RF"\nsupport_offset = [0.0, 0.0, -inf]', "expected a finite number, got -inf"),
    ('support_frame = "RF"\nsupport_offset = ["a", 0.0, 0.0]', "key 'support_offset': expected a number"),
    ('support_frame = "RF"\nlocked = { elbow = nan }', "key 'locked.elbow': expected a finite number, got nan"),
    ('support_frame = "RF"\nlocked = { elbow = true }', "key 'locked.elbow': expected a number, got True"),
    ('support_frame = "RF"\nlocked = 5', "key 'locked': expected a table"),
])
def test_config_numbers(tmp_path, capfd, edit, needle):
    err = _derive_fails(tmp_path, capfd, GOOD.replace('support_frame = "RF"', edit))
    assert needle in err, err


@pytest.mark.parametrize("table, needle", [
    ("[posture]\nknee = nan\n", "key 'posture.knee': expected a finite number, got nan"),
    ("[posture]\nknee = inf\n", "key 'posture.knee': expected a finite number, got inf"),
    ("[sole]\nx_front = nan\nx_back = -0.1\ny_left = 0.05\ny_right = -0.05\n", "key 'sole.x_front': expected a finite number"),
    ("[sole]\nx_front = -0.2\nx_back = 0.1\ny_left = 0.05\ny_right = -0.05\n", "key 'sole.x_front': the front edge (-0.2) lies behind the back edge"),
    ("[sole]\nx_front = 0.1\nx_back = -0.1\ny_left = -0.05\ny_right = 0.05\n", "key 'sole.y_left': the left edge (-0.05) lies right of the right edge"),
    ("[sole]\nx_front = 0.1\nx_back = -0.1\ny_left = 0.05\n", "key 'sole': missing 'y_right'"),
    ("[sole]\nx_front = 0.1\nx_back = -0.1\ny_left = 0.05\ny_right = -0.05\nz = 0\n", "key 'sole.z': unknown key"),
])
def test_config_tables(tmp_path, capfd, table, needle):
    text = GOOD.replace("[[extremity]]", table + "[[extremity]]")
    err = _derive_fails(tmp_path, capfd, text)
    assert needle in err, err


# -- the config: names that reach C --------------------------------------------------------
@pytest.mark.parametrize("name, needle", [
    ("a" * 5000, "key 'name': 5000 characters, at most 32"),
    ("a" * 33, "key 'name': 33 characters, at most 32"),
    ("while", "key 'name': 'while' is not a valid C identifier"),
    ("_Bool", "is not a valid C identifier"),
    ("lambda", "is not a valid C identifier"),
    ("my-bot", "'my-bot' is not a valid C identifier"),
    ("9lives", "is not a valid C identifier"),
    ("bot ", "is not a valid C identifier"),
])
def test_robot_name(tmp_path, capfd, name, needle):
    err = _derive_fails(tmp_path, capfd, GOOD.replace('name = "bot"', f'name = "{name}"'))
    assert needle in err, err


@pytest.mark.parametrize("extra, needle", [
    ('[[extremity]]\nname = "hand"\nframe = "hand"\n', "key 'extremity[1].name': duplicate extremity name 'hand'"),
    ('[[extremity]]\nname = "HAND"\nframe = "hand"\n', "extremity name 'HAND' gives the same C macros as 'hand'"),
    ('[[extremity]]\nname = "for"\nframe = "hand"\n', "key 'extremity[1].name': 'for' is not a valid C identifier"),
    ('[[extremity]]\nname = "' + "h" * 40 + '"\nframe = "hand"\n', "key 'extremity[1].name': 40 characters, at most 32"),
    ('[[extremity]]\nname = "EXT"\nframe = "hand"\n', "the name 'EXT' makes the header define BOT_EXT_NC twice"),
    ('[[extremity]]\nname = "arm"\nframe = "ha*/nd"\n', "key 'extremity[1].frame': 'ha*/nd': the generated C prints it"),
    ('[[extremity]]\nname = "arm"\n', "key 'extremity[1]': missing 'frame'"),
    ('extremity = 5\n', "key 'extremity': expected [[extremity]] tables"),
])
def test_extremity_names(tmp_path, capfd, extra, needle):
    text = GOOD if not extra.startswith("extremity =") else GOOD.split("[[extremity]]")[0]
    err = _derive_fails(tmp_path, capfd, text + extra)
    assert needle in err, err


# -- the config: the file itself -------------------------------------------------------------
def test_binary_config(tmp_path, capfd):
    (tmp_path / "robot.toml").write_bytes(b"\xff\xfe\x00name")
    err = _one_line_exit_2(capfd, ["derive", tmp_path / "robot.toml", "--out", tmp_path / "out"])
    assert "not a UTF-8 text file" in err and not (tmp_path / "out").exists()


def test_config_is_a_folder(tmp_path, capfd):
    err = _one_line_exit_2(capfd, ["derive", tmp_path, "--out", tmp_path / "out"])
    assert "cannot read config" in err


@pytest.mark.parametrize("text, needle", [
    ("", "missing key 'name'"),
    ("name = 5\n" + GOOD.split("\n", 1)[1], "key 'name': expected a non-empty string, got 5"),
    (GOOD.replace('model = "model.xml"', 'model = ""'), "key 'model': expected a non-empty string"),
    (GOOD.replace('model = "model.xml"', 'model = "model.stl"'), "key 'model': file not found"),
    ("x" * 300 + " = 1\n" + GOOD, "unknown key 'xxxx"),
    (GOOD + "x" * 300 + " = 1\n", "key 'extremity[0].xxxx"),
    ("name = 'bot\n", "invalid TOML"),
])
def test_config_file(tmp_path, capfd, text, needle):
    err = _derive_fails(tmp_path, capfd, text)
    assert needle in err and len(err) < 400, err


# -- geometry that makes no sense -------------------------------------------------------------
def test_planar_model_with_a_3d_joint(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('name="elbow" type="hinge" axis="0 1 0"', 'name="elbow" type="hinge" axis="1 0 0"')
    err = _derive_fails(tmp_path, capfd, GOOD, xml)
    assert "key 'planar': joint 'elbow': hinge axis [1.0, 0.0, 0.0] is not +-y" in err, err


def test_planar_model_with_a_tilted_placement(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('<body name="upper_arm" pos="0 0 0.28">', '<body name="upper_arm" pos="0 0 0.28" euler="0.3 0 0">')
    err = _derive_fails(tmp_path, capfd, GOOD, xml)
    assert "joint 'shoulder': its placement rotates out of the x-z plane" in err, err


def test_reversed_joint_limits(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('range="0 2.6"', 'range="2.6 0"')
    err = _derive_fails(tmp_path, capfd, GOOD, xml)
    assert "joint 'knee': reversed limits (lower 2.6 > upper 0.0)" in err, err


def test_base_is_the_support_frame(tmp_path, capfd):
    err = _derive_fails(tmp_path, capfd, GOOD.replace('base_frame = "waist"', 'base_frame = "RF"'))
    assert "key 'base_frame': 'RF' is the support frame itself" in err, err


def test_support_chain_shorter_than_the_wrench(tmp_path, capfd):
    err = _derive_fails(tmp_path, capfd, GOOD.replace('base_frame = "waist"', 'base_frame = "shank"').replace(
        "[[extremity]]\nname = \"hand\"\nframe = \"hand\"\n", ""))
    assert "support chain 'RF' -> 'shank' has 1 joint, fewer than the 3 rows of eq. 19" in err, err


def test_spherical_joint_in_a_planar_model(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('<joint name="elbow" type="hinge" axis="0 1 0" limited="true" range="-2.4 0.1"/>',
                                      '<joint name="elbow" type="ball"/>')
    err = _derive_fails(tmp_path, capfd, GOOD, xml)
    assert "joint 'elbow': unsupported joint type 'ball'" in err, err


def test_model_names_unsafe_for_c(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('name="elbow"', 'name="el&quot;bow"')
    err = _derive_fails(tmp_path, capfd, GOOD, xml)
    assert "joint 'el\"bow': the generated C prints it" in err, err


# -- model files the parsers choke on -----------------------------------------------------------
def test_truncated_mjcf(tmp_path, capfd):
    text = HRP2_XML.read_text()
    err = _derive_fails(tmp_path, capfd, GOOD, text[: len(text) // 2])
    assert "invalid XML" in err, err


def test_binary_model(tmp_path, capfd):
    err = _derive_fails(tmp_path, capfd, GOOD, bytes(range(256)) * 8)
    assert "invalid XML" in err, err


URDF = """<?xml version="1.0"?>
<robot name="r">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  LINK1
</robot>
"""


@pytest.mark.parametrize("body, needle", [
    (URDF.replace("LINK1", ""), "the model parser failed"),                                # child link missing: urdfdom complains on stderr
    (URDF.replace("LINK1", '<link name="l1"/>')[:200], "invalid XML"),                    # truncated
    (URDF.replace("LINK1", '<link name="l1"/>').replace('type="revolute"', 'type="planar"'), "joint 'j1': unsupported joint type 'planar'"),
])
def test_bad_urdf_is_one_line(tmp_path, capfd, body, needle):
    (tmp_path / "r.urdf").write_text(body)
    cfg = GOOD.replace('model = "model.xml"', 'model = "r.urdf"').replace("planar = true", "planar = false")
    err = _derive_fails(tmp_path, capfd, cfg)
    assert needle in err, err


# -- ifpc verify on a model that MuJoCo's compiler rejects ---------------------------------------
def test_verify_reports_pinocchio_then_mujoco_complaint(tmp_path, capfd):
    xml = HRP2_XML.read_text().replace('diaginertia="0.494375 0.389375 0.32375"', 'diaginertia="0.494375 0.05 0.05"')
    (tmp_path / "model.xml").write_text(xml)
    (tmp_path / "robot.toml").write_text(GOOD)
    assert main(["derive", str(tmp_path / "robot.toml"), "--out", str(tmp_path / "gen")]) == 0
    capfd.readouterr()
    code = main(["verify", str(tmp_path / "gen"), "--states", "5"])
    out, err = capfd.readouterr()
    assert code != 0
    assert "Pinocchio" in out and "d21" in out          # the Pinocchio part is reported
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "MuJoCo rejects the model" in lines[0] and "inertia" in lines[0], err


# A URDF that Pinocchio accepts and MuJoCo's compiler refuses: tests/data/triangle_inertia.urdf, the
# HRP-2 sagittal model whose link 'torso' breaks the triangle inequality (iyy + izz < ixx).
TRIANGLE = REPO / "tests" / "data" / "triangle_inertia.toml"


@pytest.fixture(scope="module")
def triangle_folder(tmp_path_factory):
    """`ifpc derive` of the triangle-inertia URDF: Pinocchio accepts it, so derive succeeds."""
    out = tmp_path_factory.mktemp("triangle") / "gen"
    assert main(["derive", str(TRIANGLE), "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("command", [
    ["verify", "{folder}", "--states", "3"],
    ["sim", "paper", "--folder", "{folder}", "--out", "{out}", "--duration", "0.1", "--quiet"],
])
def test_mujoco_rejects_a_urdf_link(tmp_path, capfd, triangle_folder, command):
    capfd.readouterr()
    argv = [a.format(folder=triangle_folder, out=tmp_path / "out") for a in command]
    err = _one_line_exit_2(capfd, argv)
    assert f"{TRIANGLE.parent / 'triangle_inertia.urdf'}: MuJoCo rejects the model" in err, err
    assert "inertia must satisfy A + B >= C" in err and "'torso'" in err, err
    assert not (tmp_path / "out").exists()


# -- command lines ------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["sim", "paper", "--duration", "nan"], "--duration must be a finite number, got nan"),
    (["sim", "paper", "--duration", "inf"], "--duration must be a finite number, got inf"),
    (["sim", "paper", "--duration", "-1"], "--duration must be a positive number s, got -1"),
    (["sim", "paper", "--duration", "0"], "--duration must be a positive number s, got 0"),
    (["sim", "paper", "--mu", "0"], "--mu must be a positive number, got 0"),
    (["sim", "paper", "--mu", "nan"], "--mu must be a finite number"),
    (["sim", "paper", "--mu", "1e9"], "--mu must be at most 10"),
    (["sim", "paper", "--scale", "-0.5"], "--scale must be a non-negative number"),
    (["sim", "paper", "--scale", "inf"], "--scale must be a finite number"),
    (["sim", "paper", "--settle", "nan"], "--settle must be a finite number"),
    (["sim", "paper", "--settle", "-2"], "--settle must be a non-negative number s"),
    (["sim", "paper", "--settle", "1e6"], "--settle must be at most 60 s"),
    (["sim", "paper", "--duration", "abc"], "--duration must be a number, got 'abc'"),
    (["sim", "paper", "--duration", "1e12"], "--duration 1e+12 s is longer than scenario paper (18 s); give at most 18"),
    (["sim", "talos-one-foot", "--duration", "18.5"], "--duration 18.5 s is longer than scenario talos-one-foot (18 s)"),
    (["check-motion", "paper", "--dt", "0"], "--dt must be a positive number s"),
    (["check-motion", "paper", "--dt", "nan"], "--dt must be a finite number"),
    (["check-motion", "paper", "--dt", "5"], "--dt must be at most 1 s"),
    (["check-motion", "paper", "--mu=-inf"], "--mu must be a finite number"),
    (["check-motion", "paper", "--scale", "-1"], "--scale must be a non-negative number"),
    (["verify", "hrp2_sagittal", "--states", "0"], "--states must be >= 1, got 0"),
    (["verify", "hrp2_sagittal", "--states", "-3"], "--states must be >= 1"),
    (["verify", "hrp2_sagittal", "--states", "2.5"], "--states must be an integer, got '2.5'"),
    (["verify", "hrp2_sagittal", "--seed", "-1"], "--seed must be a non-negative number"),
    (["verify", "hrp2_sagittal", "--tol", "0"], "--tol must be a positive number"),
    (["verify", "hrp2_sagittal", "--tol", "nan"], "--tol must be a finite number"),
    (["verify", "hrp2_sagittal", "--tol", "2"], "--tol must be at most 1"),
    (["derive", "hrp2_sagittal", "--backend", "maple"], "--backend invalid choice: 'maple'"),
    (["derive", "hrp2_sagittal", "--real", "half"], "--real invalid choice: 'half'"),
    (["frobnicate"], "command: invalid choice: 'frobnicate'"),
    (["sim", "paper"], "the following arguments are required: --out"),
    (["derive", "no_such_robot"], "no_such_robot: config file not found"),
    (["verify", "no_such_folder"], "no MANIFEST.json"),
])
def test_command_line(tmp_path, capfd, argv, needle):
    if argv[0] == "sim" and "--out" not in argv and argv[1:] != ["paper"]:
        argv = argv + ["--out", str(tmp_path / "out")]
    err = _one_line_exit_2(capfd, argv)
    assert needle in err, err
    assert not (tmp_path / "out").exists()


def test_derive_out_is_a_file(tmp_path, capfd):
    (tmp_path / "out").write_text("precious")
    err = _one_line_exit_2(capfd, ["derive", "hrp2_sagittal", "--out", tmp_path / "out"])
    assert "--out" in err and "not a folder" in err, err
    assert (tmp_path / "out").read_text() == "precious"
