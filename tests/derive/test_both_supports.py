"""Both supports (issue 11): a config with second_foot derives the model rooted at its support foot
(generated/<name>/) and the one rooted at its second foot (generated/<name>_second/), with the same
theta. The two committed folders of each bundled robot are checked against each other through their
compiled functions: the feet's relative poses are inverses, mass, CoM and momentum agree once moved
from one support frame to the other, and with both feet held the kinetic energy is the same."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bundled import ROBOTS, SECOND

from ifpc.cli import main
from ifpc.derive.config import FIRST_FOOT, ConfigError, load_config
from ifpc.derive.pipeline import derive, derive_all
from ifpc.manifest import Manifest
from ifpc.derive.config import folder_config

PAIRS = sorted((name[: -len("_second")], name) for name in SECOND)


@pytest.fixture(scope="module", params=PAIRS, ids=[p[0] for p in PAIRS])
def pair(request, compiled):
    """(first folder's model, second folder's model, the config's second_foot) of a bundled robot."""
    first, second = request.param
    return compiled(first), compiled(second), load_config(ROBOTS[first]).second_foot


def _thetas(model, n=20, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.clip(model.manifest.robot.theta_min, -np.pi, np.pi)
    hi = np.clip(model.manifest.robot.theta_max, -np.pi, np.pi)
    return [rng.uniform(lo, hi) for _ in range(n)]


def _skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def _other_support(model, foot, th):
    """Pose of the other foot's support frame in this folder's S: base pose composed with the extremity pose."""
    B, _ = model.base_pose(th)
    return B @ model.extremity(foot, th, np.zeros(model.nj)).pose


def _foot_twist_jacobian(model, foot, th):
    """6 x NJ: the twist of the other foot's frame in S (velocity of its origin ; angular velocity, S axes)."""
    B, JB = model.base_pose(th)
    ext = model.extremity(foot, th, np.zeros(model.nj))
    R, p = B[:3, :3], B[:3, :3] @ ext.pose[:3, 3]
    Je = np.zeros((6, model.nj))
    Je[:, ext.joints] = ext.jac
    lin = JB[:3] - _skew(p) @ JB[3:] + R @ Je[:3]
    ang = JB[3:] + R @ Je[3:]
    return np.vstack([lin, ang])


def test_same_joints_posture_and_limits(pair):
    one, two, _ = pair
    r1, r2 = one.manifest.robot, two.manifest.robot
    assert two.joint_names == one.joint_names and r2.joint_names == r1.joint_names
    assert (r2.theta_min, r2.theta_max, r2.posture) == (r1.theta_min, r1.theta_max, r1.posture)
    assert (r1.support, r1.other, r2.support, r2.other) == ("first", two.name, "second", one.name)
    assert one.manifest.other_folder == two.folder and two.manifest.other_folder == one.folder
    assert two.name == one.name + "_second"


def test_extremities_swap_the_feet(pair):
    """The second folder's extremities are the first's, the second foot's place taken by first_foot
    (the first's support frame and offset); the soles are exchanged."""
    one, two, foot = pair
    r1, r2 = one.manifest.robot, two.manifest.robot
    cfg = load_config(one.manifest.config_path)
    assert [e.name for e in r2.extremities] == [FIRST_FOOT if e.name == foot else e.name for e in r1.extremities]
    ff = r2.extremity(FIRST_FOOT)
    assert (ff.frame, ff.offset) == (cfg.support_frame, cfg.support_offset)
    assert r2.second_foot == FIRST_FOOT and r1.second_foot == foot
    assert (r2.sole, r2.second_sole) == (r1.second_sole, r1.sole)
    for e1, e2 in zip(r1.extremities, r2.extremities):
        if e1.name != foot:
            assert (e2.frame, e2.offset) == (e1.frame, e1.offset)
    header = (two.folder / "include" / f"{two.name}.h").read_text()
    assert f"support frame S = {r1.extremity(foot).frame}," in header


def test_first_foot_pose_is_the_inverse_of_the_second_foot_pose(pair):
    one, two, foot = pair
    for th in _thetas(one):
        T12 = _other_support(one, foot, th)        # S2 in S1
        T21 = _other_support(two, FIRST_FOOT, th)  # S1 in S2
        np.testing.assert_allclose(T12 @ T21, np.eye(4), rtol=0, atol=1e-12)
        np.testing.assert_allclose(T21, np.linalg.inv(T12), rtol=0, atol=1e-12)


def test_mass_com_and_momentum_agree(pair):
    """Same total mass; CoM and momentum about RF of folder 2 are those of folder 1 moved into S2."""
    one, two, foot = pair
    assert two.mass == one.mass
    rng = np.random.default_rng(1)
    for th in _thetas(one, seed=1):
        dth = rng.standard_normal(one.nj)
        T12 = _other_support(one, foot, th)
        R, p = T12[:3, :3], T12[:3, 3]
        np.testing.assert_allclose(two.com(th), R.T @ (one.com(th) - p), rtol=0, atol=1e-12)
        # The same (theta, dtheta) moves the robot differently on either foot: hold both feet so
        # that it is one motion, dtheta in the null space of the other foot's twist.
        A = _foot_twist_jacobian(one, foot, th)
        null = np.linalg.svd(A)[2][6:].T
        dth = null @ rng.standard_normal(null.shape[1])
        np.testing.assert_allclose(_foot_twist_jacobian(two, FIRST_FOOT, th) @ dth, 0.0, rtol=0, atol=1e-11)
        h1, h2 = one.momentum(th, dth), two.momentum(th, dth)
        lin = R.T @ h1[:3]
        ang = R.T @ (h1[3:] - np.cross(p, h1[:3]))   # about RF2 = p, in S2 axes
        np.testing.assert_allclose(h2, np.concatenate([lin, ang]), rtol=0, atol=1e-11)


def test_d11_differs_but_kinetic_energy_agrees_with_both_feet_held(pair):
    one, two, foot = pair
    rng = np.random.default_rng(2)
    for th in _thetas(one, n=10, seed=2):
        D1, D2 = one.mass_matrix(th), two.mass_matrix(th)
        assert np.abs(D1 - D2).max() > 1e-3 * np.abs(D1).max()   # a different support held
        null = np.linalg.svd(_foot_twist_jacobian(one, foot, th))[2][6:].T
        dth = null @ rng.standard_normal(null.shape[1])
        k1, k2 = dth @ D1 @ dth, dth @ D2 @ dth
        assert k1 > 0 and abs(k1 - k2) <= 1e-12 * k1


def test_folder_config_rebuilds_the_second_support(repo):
    """verify's folder_config of a second folder is the config derive rooted at the second foot."""
    for _, second in PAIRS:
        manifest, cfg = folder_config(repo / "generated" / second)
        res = derive(ROBOTS[second[: -len("_second")]], out=repo / "generated" / second, support="second")
        assert cfg == res.config
        assert cfg.support == "second" and cfg.name == second == manifest.robot.name
        assert [e.name for e in cfg.extremities] == [e.name for e in manifest.robot.extremities]


@pytest.mark.reference
def test_verify_command_passes_on_a_second_folder(repo, capsys):
    assert main(["verify", str(repo / "generated" / "alexander_rf_second"), "--states", "20"]) == 0
    out = capsys.readouterr().out
    assert "extremity.first_foot.pose" in out and "alexander_rf_second: PASS" in out


def test_rooted_at_second_foot_config():
    cfg = load_config(ROBOTS["talos_rf"])
    two = cfg.rooted_at_second_foot()
    assert (two.name, two.support, two.other, cfg.other) == ("talos_rf_second", "second", "talos_rf", "talos_rf_second")
    assert (two.support_frame, two.support_offset) == ("left_sole_link", (0.0, 0.0, 0.0))
    assert [(e.name, e.frame) for e in two.extremities] == [
        ("right_hand", "gripper_right_base_link"), ("left_hand", "gripper_left_base_link"), ("first_foot", "right_sole_link")]
    assert two.second_foot == "first_foot" and two.sole == cfg.sole.mirrored() and two.second_sole == cfg.sole
    assert (two.base_frame, two.locked, two.planar, two.text, two.posture) == (cfg.base_frame, cfg.locked, cfg.planar, cfg.text, cfg.posture)
    with pytest.raises(ConfigError, match="already rooted at the second foot"):
        two.rooted_at_second_foot()
    with pytest.raises(ConfigError, match="key 'second_foot'"):
        load_config(ROBOTS["hrp2_sagittal"]).rooted_at_second_foot()


def test_a_config_without_second_foot_writes_one_folder(tmp_path, repo):
    cfg = ROBOTS["hrp2_sagittal"]
    assert len(derive_all(cfg)) == 1
    assert main(["derive", str(cfg), "--out", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    r = Manifest.load(tmp_path / "out").robot
    assert (r.support, r.other) == ("first", None) and Manifest.load(tmp_path / "out").other_folder is None
    with pytest.raises(ConfigError, match="key 'second_foot'"):
        derive(cfg, support="second")


def _talos_copy(tmp_path, text):
    """The bundled Talos config (its model from example-robot-data), edited, in tmp_path."""
    base = ROBOTS["talos_rf"].read_text()
    path = tmp_path / "robot.toml"
    path.write_text(text(base))
    return path


def test_an_extremity_named_first_foot_is_refused(tmp_path, capfd):
    cfg = _talos_copy(tmp_path, lambda t: t.replace('name = "left_hand"', 'name = "First_Foot"'))
    assert main(["derive", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capfd.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key 'extremity[1].name'" in err and "first_foot" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "out_second").exists()


def test_a_name_too_long_for_the_second_prefix_is_refused(tmp_path, capfd):
    cfg = _talos_copy(tmp_path, lambda t: t.replace('name = "talos_rf"', f'name = "{"t" * 30}"'))
    assert main(["derive", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capfd.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key 'name'" in err and "at most 25" in err
    assert not (tmp_path / "out").exists()


def test_a_second_support_chain_too_short_is_refused(tmp_path, capfd):
    """The second foot's chain to B is checked like the support chain: here a locked left knee."""
    cfg = _talos_copy(tmp_path, lambda t: t.replace("locked = { ", "locked = { leg_left_4_joint = 0.8, ").replace(
        "leg_left_4_joint = 0.859395\n", ""))
    assert main(["derive", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capfd.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key 'base_frame'" in err and "rooted at second_foot 'left_foot'" in err
    assert not (tmp_path / "out").exists()


def test_manifest_without_the_support_fields_loads(repo):
    """Folders written before the second support (no robot.support, robot.other) still load, as first supports."""
    doc = json.loads((repo / "generated" / "talos_rf" / "MANIFEST.json").read_text())
    del doc["robot"]["support"], doc["robot"]["other"]
    r = Manifest.from_dict(doc).robot
    assert (r.support, r.other) == ("first", None)


def test_out_second_must_not_be_a_file(tmp_path, capfd):
    (tmp_path / "out_second").write_text("not a folder\n")
    assert main(["derive", str(ROBOTS["alexander_rf"]), "--out", str(tmp_path / "out")]) == 2
    err = capfd.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "out_second: exists and is not a folder" in err
    assert not (tmp_path / "out").exists()
