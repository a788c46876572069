"""The robot's visual meshes in the simulated world (``WorldOptions(visual_meshes=True)``, for ``--video``):
they load, are non-colliding and massless, change nothing in the physics, and are what a video frame shows."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ifpc import bundled
from ifpc.derive.config import load_config
from ifpc.runtime import load
from ifpc.sim.harness import Harness, posture_hold
from ifpc.sim.mjmodel import clean_urdf
from ifpc.sim.world import WorldOptions, build_world

pytestmark = pytest.mark.sim

ROBOTS = {"talos": "talos_rf", "hrp2": "hrp2_sagittal"}
MESH = int(mujoco.mjtGeom.mjGEOM_MESH)


def _setup(key):
    config = load_config(bundled.config_path(ROBOTS[key]))
    return config, load(bundled.generated_folder(ROBOTS[key])).joint_names


def _world(config, joint_names, visual_meshes):
    return build_world(config, joint_names, options=WorldOptions(visual_meshes=visual_meshes))


@pytest.fixture(scope="module")
def talos():
    """The Talos worlds without and with visual meshes."""
    config, names = _setup("talos")
    return config, names, _world(config, names, False), _world(config, names, True)


def _mesh_geoms(model):
    return [g for g in range(model.ngeom) if int(model.geom_type[g]) == MESH]


def _full_m(world):
    M = np.zeros((world.model.nv, world.model.nv))
    mujoco.mj_fullM(world.model, world.data, M)
    return M


# ----------------------------------------------------------------------------- physics unchanged


@pytest.mark.parametrize("key", list(ROBOTS))
def test_visual_meshes_change_no_physics(key):
    """Bit for bit: masses, inertias, the mass matrix and subtree CoMs at the placed state, servo gains,
    and the state after 0.5 s of servos holding the posture on the floor (contacts included)."""
    config, names = _setup(key)
    plain, vis = _world(config, names, False), _world(config, names, True)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass", "dof_armature",
                  "actuator_gainprm", "actuator_biasprm"):
        np.testing.assert_array_equal(getattr(vis.model, field), getattr(plain.model, field), err_msg=field)
    np.testing.assert_array_equal(_full_m(vis), _full_m(plain))
    np.testing.assert_array_equal(vis.data.subtree_com, plain.data.subtree_com)
    assert vis.mass == plain.mass
    for w in (plain, vis):
        mujoco.mj_step(w.model, w.data, nstep=1000)
    np.testing.assert_array_equal(vis.data.qpos, plain.data.qpos)
    np.testing.assert_array_equal(vis.data.sensordata, plain.data.sensordata)


def test_meshes_load_only_when_asked(talos):
    _, _, plain, vis = talos
    assert plain.model.nmesh == 0 and not _mesh_geoms(plain.model)
    assert vis.model.nmesh > 30


# ----------------------------------------------------------------------------- the mesh geoms


def test_talos_mesh_geoms_are_visual_only(talos):
    """Every Talos link with an STL visual has its mesh geom: non-colliding, in the visual group 1, and
    massless (each body's mass is the URDF <inertial> mass alone)."""
    config, _, _, vis = talos
    m = vis.model
    meshes = _mesh_geoms(m)
    robot = ET.parse(config.model_path).getroot()
    with_mesh = {link.get("name") for link in robot.findall("link") if link.find("visual/geometry/mesh") is not None}
    assert {m.body(m.geom_bodyid[g]).name for g in meshes} == with_mesh
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 and m.geom_group[g] == 1 for g in meshes)
    for link in robot.findall("link"):
        mass = float(link.find("inertial/mass").get("value"))
        assert m.body(link.get("name")).mass[0] == pytest.approx(mass, rel=1e-15, abs=0), link.get("name")


def test_a_dae_visual_is_dropped_and_its_link_keeps_the_skeleton(talos, tmp_path):
    """A visual MuJoCo cannot read (DAE) is dropped; that link gets skeleton capsules to its children."""
    config, names, _, _ = talos
    robot = ET.parse(config.model_path).getroot()
    (knee,) = [link for link in robot.findall("link") if link.get("name") == "leg_right_4_link"]
    dae = tmp_path / "knee.dae"
    dae.write_text("<COLLADA/>")
    knee.find("visual/geometry/mesh").set("filename", str(dae))
    urdf = tmp_path / "talos_dae.urdf"
    ET.ElementTree(robot).write(urdf)
    assert "knee.dae" not in clean_urdf(urdf, visuals=True)

    world = _world(dataclasses.replace(config, model_path=urdf), names, True)
    m = world.model
    geoms = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name == "leg_right_4_link"]
    assert geoms and all(int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE) for g in geoms)
    assert {m.body(m.geom_bodyid[g]).name for g in _mesh_geoms(m)} >= {"leg_right_3_link", "leg_right_5_link"}
    assert all(int(m.geom_type[g]) == MESH for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name == "leg_right_3_link")


# ----------------------------------------------------------------------------- rendering


def _frame(world, tmp_path, tag):
    """One frame with the overlay after 0.2 s of standing (skips when offscreen rendering is unavailable)."""
    from ifpc.sim.video import VideoRecorder, VideoUnavailable

    theta = world.data.qpos[world.theta_qadr].copy()
    h = Harness(world, control_dt=0.005)
    h.reset(theta)
    h.run(posture_hold(theta), 0.2)
    try:
        rec = VideoRecorder(world, tmp_path / f"{tag}.mp4", control_dt=0.005)
    except VideoUnavailable as exc:
        pytest.skip(str(exc))
    try:
        return rec.frame(h.sample(), zmp_ref=np.zeros(2)).astype(int)
    finally:
        rec.close()


def test_mesh_frame_differs_from_the_skeleton(talos, tmp_path):
    """The rendered meshes cover more of the image than the skeleton; both frames show the overlay."""
    _, _, plain, vis = talos
    skeleton, meshes = _frame(plain, tmp_path, "skeleton"), _frame(vis, tmp_path, "meshes")
    assert skeleton.shape == meshes.shape == (480, 640, 3)
    changed = np.abs(meshes - skeleton).max(axis=2) > 30
    assert changed.mean() > 0.05
    for f in (skeleton, meshes):
        r, g, b = f[..., 0], f[..., 1], f[..., 2]
        assert ((r > 150) & (g < 80) & (b < 80)).sum() > 50   # the force arrow and the measured ZMP
        assert ((r > 150) & (g > 120) & (b < 60)).sum() > 20  # the yellow CoM
