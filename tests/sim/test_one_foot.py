"""`ifpc sim one-foot --robot CONFIG` on any humanoid (shortened here: double support, the CoM over the
support sole, the second foot up; CI runs the full 18 s), on a bundled robot and on a config this test
writes, in angle and torque mode; its one-line refusals. The paper's and Talos' scenarios in torque mode."""

from __future__ import annotations

import json

import pytest

from ifpc.cli import main
from ifpc.derive.config import erd_share_dir

pytestmark = pytest.mark.sim



#: Unitree G1: its ankle roll joints (+-0.26 rad) cannot carry the CoM over one sole with the base level
G1 = """\
name = "g1_rf"
model = "{model}"
support_frame = "right_ankle_roll_link"
support_offset = [0.0, 0.0, -0.035]
base_frame = "pelvis"
planar = false
second_foot = "left_foot"

[[extremity]]
name = "left_foot"
frame = "left_ankle_roll_link"
offset = [0.0, 0.0, -0.035]
"""


def _run(tmp_path, capsys, *argv):
    rc = main(["sim", *map(str, argv), "--out", str(tmp_path / "o"), "--quiet"])
    out, err = capsys.readouterr()
    m = json.loads((tmp_path / "o" / "metrics.json").read_text()) if (tmp_path / "o" / "metrics.json").is_file() else None
    return rc, err, m


def _passed(m) -> dict[str, bool]:
    return {c["name"]: c["pass"] for c in m["checks"]}


@pytest.mark.slow
@pytest.mark.parametrize("mode, duration", [("angle", "18"), ("torque", "3.5")])
def test_one_foot_on_a_config_the_test_writes(tmp_path, capsys, minimal_config, mode, duration):
    """The whole scenario in angle mode (CoM ellipse and hand circles included), its start in torque mode."""
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", minimal_config, "--duration", duration, "--mode", mode)
    assert rc == 0, (err, m and m["checks"])
    assert not m["fell"] and m["mode"] == mode
    assert m["foot_tilt_max_deg"]["value"] < 1.0
    assert m["zmp_margin_min_single"]["value"] >= 0.01          # on one foot from t = 2 s
    assert m["fz_mean_rel_error"] <= 0.03
    assert any("leg length" in c for c in m["planner_choices"])  # the motion was scaled to this robot
    if mode == "torque":
        assert m["tau_sat_ticks"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["angle", "torque"])
def test_one_foot_on_the_legs_only_alexander(tmp_path, capsys, mode):
    """No hands to circle; L_G from the kinematic plan (with L_G = 0 its pelvis rolls a hip past its limit)."""
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", "alexander", "--duration", "3.5", "--mode", mode)
    assert rc == 0 and all(_passed(m).values()), (err, m and m["checks"])
    assert any(c.startswith("no hand circles") for c in m["planner_choices"])
    assert any(c.startswith("L_G from a kinematic plan") for c in m["planner_choices"])


def test_a_robot_whose_legs_cannot_carry_the_com_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "g1.toml"
    cfg.write_text(G1.format(model=erd_share_dir() / "g1_description/urdf/g1_29dof_rev_1_0.urdf"))
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", cfg)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "ifpc: robot g1_rf: scenario 'one-foot': the kinematic plan of the motion takes " in err
    assert "ankle_roll_joint" in err and "past its limit" in err
    assert not (tmp_path / "o").exists()


def test_a_posture_beyond_the_effort_limits_is_one_line(tmp_path, capsys):
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", "simple_humanoid")
    assert rc == 2 and err.strip() == (
        "ifpc: robot simple_humanoid_rf cannot hold its posture for scenario 'one-foot': joint WAIST_P needs "
        "-79.6 N m at rest, beyond its effort limit [-30, 30] N m (model file <limit effort>); nothing simulated")
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name, duration", [("paper", 3.0), ("talos-one-foot", 3.5)])
def test_bundled_scenarios_in_torque_mode(tmp_path, capsys, name, duration):
    rc, err, m = _run(tmp_path, capsys, name, "--mode", "torque", "--duration", duration)
    assert rc == 0 and all(_passed(m).values()), m["checks"]
    assert m["mode"] == "torque" and m["tau_sat_ticks"] == 0


def test_one_foot_needs_a_robot(tmp_path, capsys):
    rc, err, m = _run(tmp_path, capsys, "one-foot")
    assert rc == 2 and err.strip() == ("ifpc: scenario 'one-foot' runs on a robot you give: --robot CONFIG "
                                       "(or --folder FOLDER)")
    assert not (tmp_path / "o").exists()


def test_one_foot_needs_a_second_foot(tmp_path, capsys, minimal_config):
    cfg = tmp_path / "robot.toml"
    cfg.write_text(minimal_config.read_text().replace('second_foot = "left_foot"\n', ""))
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", cfg)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert err.startswith(f"ifpc: {cfg}: no second_foot: scenario 'one-foot' needs the other foot")
    assert not (tmp_path / "o").exists()


def test_robot_and_folder_are_exclusive(tmp_path, capsys):
    rc, err, m = _run(tmp_path, capsys, "one-foot", "--robot", "talos", "--folder", "talos")
    assert rc == 2 and err.strip() == "ifpc: give --robot CONFIG or --folder FOLDER, not both"


def test_bad_mode(tmp_path, capsys):
    assert main(["sim", "paper", "--out", str(tmp_path / "o"), "--mode", "current"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--mode invalid choice: 'current'" in err
