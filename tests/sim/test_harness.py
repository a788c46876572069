"""The MuJoCo harness on its own (ifpc.sim.world, measure, harness): world building, measurements,
a joint-space PD posture hold, and MuJoCo's momentum against the generated model's."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ifpc import bundled
from ifpc.conventions import G0, Sole
from ifpc.derive.config import load_config
from ifpc.runtime import load
from ifpc.sim import measure
from ifpc.sim.harness import Command, Harness, Log, posture_hold
from ifpc.sim.metrics import compute_metrics
from ifpc.sim.mjcheck import build_model, mujoco_momentum
from ifpc.sim.world import FrameError, WorldOptions, build_world

pytestmark = pytest.mark.sim

ROBOTS = {
    "hrp2": (bundled.config_path("hrp2_sagittal"), bundled.generated_folder("hrp2_sagittal"), ("RF",)),
    "talos": (bundled.config_path("talos_rf"), bundled.generated_folder("talos_rf"),
              ("right_sole_link", "left_sole_link")),
}


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request):
    cfg_path, folder, feet = ROBOTS[request.param]
    config = load_config(cfg_path)
    gen = load(folder)
    theta0 = np.array([config.posture.get(n, 0.0) for n in gen.joint_names])
    world = build_world(config, gen.joint_names, options=WorldOptions(feet=feet), posture=theta0)
    return request.param, config, gen, world, theta0


def _hold(world, theta0, seconds):
    h = Harness(world, control_dt=0.005)
    h.reset(theta0)
    return h, h.run(posture_hold(theta0), seconds)


# ----------------------------------------------------------------------------- world


def test_world_soles_match_the_config(robot):
    name, config, gen, world, theta0 = robot
    m, d = world.model, world.data
    world.place(theta0)
    sole = config.sole
    f = world.support
    size = m.geom_size[f.sole_geom]
    assert np.allclose(2 * size[:2], [sole.x_front - sole.x_back, sole.y_left - sole.y_right], atol=1e-12)
    # S at the origin, level; the support sole's bottom face on the floor
    R, p = measure.foot_pose(world, f)
    assert np.allclose(R, np.eye(3), atol=1e-9) and np.allclose(p, 0.0, atol=1e-9)
    corners = _box_corners(m, d, f.sole_geom)
    assert abs(corners[:, 2].min()) < 1e-9
    assert np.allclose(corners[:, 2].min() + 0.0, 0.0, atol=1e-9)
    xy = corners[corners[:, 2] < 1e-9][:, :2]
    assert np.allclose(xy[:, 0].min(), sole.x_back, atol=1e-9) and np.allclose(xy[:, 0].max(), sole.x_front, atol=1e-9)
    assert np.allclose(xy[:, 1].min(), sole.y_right, atol=1e-9) and np.allclose(xy[:, 1].max(), sole.y_left, atol=1e-9)
    # only soles and the floor collide; one servo per theta joint (and locked joint) with armature
    colliding = {g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert colliding == {world.floor_geom} | {ft.sole_geom for ft in world.feet}
    assert m.nu == world.nj + len(config.locked)
    assert np.all(world.kp > 0) and np.all(world.kv > 0)
    assert np.all(m.dof_armature[world.theta_dadr] > 0)
    assert abs(world.mass - gen.mass) < 1e-9 * gen.mass
    assert m.opt.timestep <= 0.001


def _box_corners(m, d, g):
    R = d.geom_xmat[g].reshape(3, 3)
    s = m.geom_size[g]
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return d.geom_xpos[g] + (signs * s) @ R.T


def test_placed_state_matches_the_generated_model(robot):
    """Joint order by name: the measured base pose, CoM and extremity poses equal the generated terms."""
    name, config, gen, world, theta0 = robot
    rng = np.random.default_rng(3)
    theta = theta0 + 0.05 * rng.standard_normal(gen.nj)
    world.place(theta)
    st = measure.state(world)
    assert np.allclose(st.theta, theta, atol=1e-12)
    T_gen, _ = gen.base_pose(theta)
    assert np.allclose(st.base_pose, T_gen, atol=1e-9)
    assert np.allclose(st.com, gen.com(theta), atol=1e-9)
    h = Harness(world, frames={e.name: e.frame for e in config.extremities})
    h.rf0, h.com0 = np.zeros(3), st.com
    s = h.sample()
    for e in config.extremities:
        assert np.allclose(s.frames_B[e.name], gen.extremity(e.name, theta, np.zeros(gen.nj)).pose, atol=1e-9)


def test_missing_foot_frame_is_a_frame_error():
    cfg_path, folder, _ = ROBOTS["hrp2"]
    config = load_config(cfg_path)
    gen = load(folder)
    with pytest.raises(FrameError, match="no body or site named 'nope'"):
        build_world(config, gen.joint_names, options=WorldOptions(feet=("RF", "nope")))


# ----------------------------------------------------------------------------- posture hold


def test_posture_hold_stands_still(robot):
    """Joint-space PD posture hold in half-sitting: no fall, fz = m g, ZMP under the CoM."""
    name, config, gen, world, theta0 = robot
    h, log = _hold(world, theta0, 4.0)  # Talos drops onto its left sole (0.3 mm up) and sways: let it settle
    assert not log.meta["fell"]
    t = log["t"]
    late = t > 3.5
    mg = world.mass * G0
    assert abs(np.mean(log["fz"][late]) - mg) <= 0.01 * mg
    assert abs(np.mean(log["fz_ft"][late]) - mg) <= 0.01 * mg
    assert np.max(np.abs(log["zmp_x"][late] - log["com_x"][late])) < 2e-3
    if "zmp_y" in log:
        assert np.max(np.abs(log["zmp_y"][late] - log["com_y"][late])) < 5e-3
    assert np.max(log["foot_tilt_deg"]) < 0.5  # Talos: the right sole rolls ~0.1 deg as the robot settles on both
    assert np.max(log["foot_slip"]) < 2e-4
    # the ankle F/T sensor gives the contact wrench (static foot)
    s = h.sample()
    assert np.allclose(s.wrench_ft, s.wrench, atol=0.01 * mg)


def test_contact_wrench_moment_is_about_rf(robot):
    """ty and tx about RF agree with the contact points: ZMP = pressure centre of the contacts."""
    name, config, gen, world, theta0 = robot
    _hold(world, theta0, 0.5)
    m, d = world.model, world.data
    buf = np.zeros(6)
    f_tot, p_weighted = 0.0, np.zeros(2)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, buf)
        f_tot += buf[0]
        p_weighted += buf[0] * c.pos[:2]
    w = measure.contact_wrench(world)
    assert abs(w[2] - f_tot) < 1e-6 * f_tot
    # (the contact points sit ~0.5 mm below the floor, where the tangential forces act: 2e-5 m)
    assert np.allclose(measure.zmp(w), p_weighted / f_tot - d.site_xpos[world.support.site][:2], atol=2e-5)


# ----------------------------------------------------------------------------- momentum


@pytest.mark.reference
@pytest.mark.parametrize("key", list(ROBOTS))
def test_mujoco_momentum_matches_generated(key):
    """MuJoCo's subtree linear velocity and angular momentum (support foot held, base velocity from
    the constraint), moved to RF, equal the generated momentum h_S."""
    cfg_path, folder, _ = ROBOTS[key]
    config = load_config(cfg_path)
    gen = load(folder)
    mj = build_model(config.model_path)
    rng = np.random.default_rng(7)
    theta0 = np.array([config.posture.get(n, 0.0) for n in gen.joint_names])
    for _ in range(5):
        th = theta0 + 0.2 * rng.standard_normal(gen.nj)
        dth = rng.standard_normal(gen.nj)
        h = mujoco_momentum(None, joint_names=gen.joint_names, locked=config.locked, support_frame=config.support_frame,
                            support_offset=config.support_offset, theta=th, dtheta=dth, model=mj)
        hg = gen.momentum(th, dth)
        hm = measure.planar(h) if gen.planar else h
        assert np.max(np.abs(hm - hg)) <= 1e-9 * max(1.0, np.max(np.abs(hg)))


def test_measured_momentum_while_standing_matches_generated():
    """The harness's measured momentum (free base, foot on the ground) against the generated h_S."""
    cfg_path, folder, feet = ROBOTS["hrp2"]
    config = load_config(cfg_path)
    gen = load(folder)
    theta0 = np.array([config.posture.get(n, 0.0) for n in gen.joint_names])
    world = build_world(config, gen.joint_names, options=WorldOptions(feet=feet))
    h = Harness(world)
    h.reset(theta0)
    # move the arm with the servos: the foot stays put, so h_S (generated, theta rates) = measured
    traj = theta0.copy()

    def policy(t, s):
        traj[4] = theta0[4] - 0.3 * np.sin(2.0 * t)
        return posture_hold(traj)(t, s)

    log = h.run(policy, 0.6)
    assert not log.meta["fell"]
    st = measure.state(world)
    hm = measure.planar(st.momentum)
    hg = gen.momentum(st.theta, st.dtheta)
    assert np.max(np.abs(hm - hg)) < 0.02 * max(1.0, np.max(np.abs(hg)))


# ----------------------------------------------------------------------------- pieces


def test_servo_targets_are_continuous():
    cfg_path, folder, feet = ROBOTS["hrp2"]
    config = load_config(cfg_path)
    gen = load(folder)
    world = build_world(config, gen.joint_names)
    rng = np.random.default_rng(0)
    for mode in ("accel", "hermite"):
        h = Harness(world, servo_interp=mode)
        h.reset(np.zeros(gen.nj))
        th, dth = np.zeros(gen.nj), np.zeros(gen.nj)
        prev_end = None
        for _ in range(5):
            dd = rng.standard_normal(gen.nj)
            dth = dth + h.control_dt * dd
            th = th + h.control_dt * dth
            h.command(th, dth)
            start = h.servo_targets(0.0)
            if prev_end is not None:
                assert np.allclose(start[0], prev_end[0], atol=1e-12) and np.allclose(start[1], prev_end[1], atol=1e-12)
            prev_end = h.servo_targets(h.control_dt)
        if mode == "accel":  # constant acceleration = the controller's
            a0 = (h.servo_targets(0.002)[1] - h.servo_targets(0.001)[1]) / 0.001
            assert np.allclose(a0, dd, atol=1e-9)


def _servo_run(world, theta0, interp, history, pushes=None):
    """Angle-mode servo stepping over 60 ticks of varying references (consistent, without rates, and jumps):
    (the state and servo controls after each tick, the harness)."""
    h = Harness(world, servo_interp=interp, ctrl_history=history)
    h.reset(theta0)
    h.pushes = pushes
    th, dth, rows = theta0.copy(), np.zeros(world.nj), []
    for k in range(60):
        dth = dth + h.control_dt * 3.0 * np.sin(0.2 * k + np.arange(world.nj))
        th = th + h.control_dt * dth
        h.command(th + (0.002 if k % 25 == 10 else 0.0), None if k % 7 == 3 else dth)
        h.advance()
        d = world.data
        rows.append(np.concatenate([[d.time], d.qpos, d.qvel, d.ctrl, d.actuator_force]))
    return np.array(rows), h


@pytest.mark.parametrize("interp", ["accel", "hermite", "linear", "hold"])
def test_history_stepping_is_the_per_step_stepping(robot, interp):
    """Angle mode steps a control period in one mj_step call, the servo controls of its physics steps
    in the actuators' history buffers: the same trajectory, to the bit, as writing ctrl before each step."""
    name, config, gen, world, theta0 = robot
    fast, h = _servo_run(world, theta0, interp, history=True)
    assert h._history is not None
    slow, h_slow = _servo_run(world, theta0, interp, history=False)
    assert h_slow._history is None
    assert np.array_equal(fast, slow)
    # the delay is on only while the harness steps: ctrl (the last step's control) drives the servos otherwise
    assert not np.any(world.model.actuator_delay)


def test_history_stepping_with_pushes(robot):
    name, config, gen, world, theta0 = robot
    from ifpc.sim.faults import Push, PushSchedule

    def pushes():
        return PushSchedule([Push((30.0, 0.0, 0.0), t=0.05, duration=0.1)], world.base_body, t0=0.0,
                            timestep=world.model.opt.timestep)
    fast, _ = _servo_run(world, theta0, "accel", history=True, pushes=pushes())
    slow, _ = _servo_run(world, theta0, "accel", history=False, pushes=pushes())
    assert np.array_equal(fast, slow)


def test_one_mj_step_call_per_period(robot, monkeypatch):
    """No Python between the physics steps: per control period one mj_step(model, data, nstep=substeps - 1) with
    the sensors off (mjDSBL_SENSOR: nobody reads them before the period's end) and one mj_step(model, data) with
    them on, the flags restored after; the world's theta servos have a history buffer of at least a period's
    steps, the locked joints' servos none."""
    name, config, gen, world, theta0 = robot
    m = world.model
    assert np.all(m.actuator_history[world.theta_act, 0] >= 10) and np.all(m.actuator_history[world.theta_act, 1] == 0)
    assert np.all(m.actuator_historyadr[world.locked_act] < 0) and not np.any(m.actuator_delay)
    import ifpc.sim.harness as harness_module
    assert harness_module._sensors_skippable(m) and m.nsensor > 0
    off = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    flags0 = m.opt.disableflags
    calls = []
    step = mujoco.mj_step

    def counting(model, data, nstep=1):
        calls.append((nstep, bool(model.opt.disableflags & off)))
        step(model, data, nstep)
    monkeypatch.setattr(harness_module.mujoco, "mj_step", counting)
    h, log = _hold(world, theta0, 0.05)
    assert calls == [(h.substeps - 1, True), (1, False)] * 10 and h.substeps == 10
    assert m.opt.disableflags == flags0
    assert np.allclose(world.data.ctrl[world.theta_act], theta0, atol=1e-12)


def test_sensors_off_in_a_period_change_nothing(robot):
    """The period's first steps without the sensors: the same trajectory and sensor readings, to the bit, as
    every step computing them (a model the harness does not skip on: a sensor with a plugin, history or delay,
    reads every step)."""
    name, config, gen, world, theta0 = robot
    import ifpc.sim.harness as harness_module
    runs = []
    for skip in (True, False):
        world.place(theta0)
        h = Harness(world)
        h.reset(theta0)
        if not skip:
            h._sensor_skip = (world.model, False, world.model.opt)
        direction = np.random.default_rng(3).uniform(-1, 1, theta0.size)
        log = h.run(lambda t, s: Command(theta0 + 0.01 * np.sin(2 * np.pi * 2 * t) * direction), 0.1)
        runs.append((world.data.qpos.copy(), world.data.qvel.copy(), world.data.sensordata.copy(), log["fz_ft"]))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
    assert harness_module._sensors_skippable(world.model)


def test_log_csv_round_trip(tmp_path, read_log):
    log = Log()
    log.add({"t": 0.0, "a": 1.5, "status": "OK", "fell": False})
    log.add({"t": 0.005, "b": 2.0, "status": "DAMPED", "fell": True, "ncon": np.int64(4)})
    log.add({"t": 0.01, "a": 1 / 3, "status": "OK", "fell": 0})
    log.write_csv(tmp_path / "log.csv")
    # the format is a contract (examples, firmware tools): header, %.9g numbers, integers, nan, bare strings
    assert (tmp_path / "log.csv").read_text() == ("t,a,status,fell,b,ncon\n"
                                                  "0,1.5,OK,0,nan,nan\n"
                                                  "0.005,nan,DAMPED,1,2,4\n"
                                                  "0.01,0.333333333,OK,0,nan,nan\n")
    back = read_log(tmp_path / "log.csv")
    assert back.n == 3 and list(back.columns) == ["t", "a", "status", "fell", "b", "ncon"]
    assert np.isnan(back["a"][1]) and back["b"][1] == 2.0 and back.columns["status"] == ["OK", "DAMPED", "OK"]


def test_zmp():
    assert np.allclose(measure.zmp([0, 0, 100.0, 2.0, -3.0, 0]), [0.03, 0.02])
    assert np.all(np.isnan(measure.zmp([0, 0, 0.0, 1, 1, 0])))
    assert np.all(np.isnan(measure.zmp([0, 0, 1e-7, 1, 1, 0])))   # below min_fz: no contact


def test_zmp_margin_is_the_signed_distance_to_the_polygon():
    """compute_metrics' ZMP margin (3D) is ifpc.conventions.polygon_margin: the distance to the nearest
    edge inside, minus the Euclidean distance to the polygon outside (beyond a corner too: the distance
    to the corner, not to the nearest edge line)."""
    poly = Sole(x_front=0.1, x_back=-0.1, y_left=0.05, y_right=-0.05).corners()

    def margin(*zmp):
        log = Log()
        for k, (x, y) in enumerate(zmp):
            log.add({"t": 0.005 * k, "zmp_x": x, "zmp_y": y, "foot_tilt_deg": 0.0, "foot_slip": 0.0,
                     "phase": "single"})
        m = compute_metrics(log, windows={}, polygons={"single": poly}, planar=False)["zmp_margin_min"]
        return m["value"], m["t"]

    assert margin((0.0, 0.0), (0.09, 0.0)) == pytest.approx((0.01, 0.005), abs=1e-12)
    assert margin((0.0, 0.0), (0.2, 0.0)) == pytest.approx((-0.1, 0.005), abs=1e-12)     # out of the front edge
    assert margin((0.13, 0.09), (0.0, 0.0)) == pytest.approx((-0.05, 0.0), abs=1e-12)    # (0.03, 0.04) off a corner
    assert margin((np.nan, np.nan), (0.09, 0.0)) == pytest.approx((0.01, 0.005), abs=1e-12)  # no contact: skipped
