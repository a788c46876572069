"""The C measurement (sim/c/ifpc_sim.c through ifpc.sim.measure and Harness.sample) against the straightforward
per-contact, per-foot and per-frame formulas in numpy: the same numbers to the bit where both do the same
operations in the same order, and within a few units in the last place of the vector's scale where numpy's
BLAS sums a matrix product in its own order; and Log's row batching against a plain column append."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from ifpc import bundled
from ifpc.conventions import G0
from ifpc.derive.config import load_config
from ifpc.runtime import load
from ifpc.sim import measure
from ifpc.sim.harness import Harness, Log, posture_hold
from ifpc.sim.world import WorldOptions, build_world

pytestmark = pytest.mark.sim

ROBOTS = {
    "hrp2": ("hrp2_sagittal", ("RF",)),
    "talos": ("talos_rf", ("right_sole_link", "left_sole_link")),
}


def _world(name, **options):
    robot, feet = ROBOTS[name]
    config = load_config(bundled.config_path(robot))
    gen = load(bundled.generated_folder(robot))
    theta0 = np.array([config.posture.get(n, 0.0) for n in gen.joint_names])
    world = build_world(config, gen.joint_names, options=WorldOptions(feet=feet, **options), posture=theta0)
    return config, world, theta0


def _stand(world, theta0, frames=None, seconds=0.2, push=None):
    h = Harness(world, control_dt=0.005, frames=frames)
    h.reset(theta0)
    direction = np.random.default_rng(1).uniform(-1, 1, theta0.size)

    def policy(t, s):  # a gently swaying posture: contact forces, tangential ones too, and moving frames
        return posture_hold(theta0 + 0.003 * np.sin(2 * np.pi * 3 * t) * direction)(t, s)

    h.run(policy, seconds)
    h.sway = policy
    return h


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def contact_wrenches_loop(world, point):
    """The per-contact loop: mj_contactForce, the contact frame's rows to S axes, the torque moved to point."""
    m, d = world.model, world.data
    by_geom = {f.sole_geom: f.name for f in world.feet}
    out = {f.name: np.zeros(6) for f in world.feet}
    buf = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 == world.floor_geom and g2 in by_geom:
            sign, foot = 1.0, by_geom[g2]
        elif g2 == world.floor_geom and g1 in by_geom:
            sign, foot = -1.0, by_geom[g1]
        else:
            continue
        if c.efc_address < 0:
            continue
        mujoco.mj_contactForce(m, d, i, buf)
        frame = c.frame.reshape(3, 3)
        f = sign * (frame.T @ buf[:3])
        t = sign * (frame.T @ buf[3:])
        w = out[foot]
        w[:3] += f
        w[3:] += t + _cross(c.pos - point, f)
    return out


def foot_ft_wrench(world, foot, point):
    """One foot's ground wrench from its ankle F/T sensor, about point: ground = -parent - gravity of the mass
    below the sensor (standing foot), the parent's wrench rotated from the sensor site's axes."""
    d = world.data
    R = d.site_xmat[foot.ft_site].reshape(3, 3)
    p = d.site_xpos[foot.ft_site]
    f_par = R @ d.sensordata[foot.force_adr:foot.force_adr + 3]
    t_par = R @ d.sensordata[foot.torque_adr:foot.torque_adr + 3]
    c = d.subtree_com[foot.ft_body]
    w_grav = np.array([0.0, 0.0, foot.subtree_mass * G0])  # minus the weight: m g e_z
    f = -f_par + w_grav
    t = -(t_par + _cross(p - point, f_par)) + _cross(c - point, w_grav)
    return np.concatenate([f, t])


def ft_wrench_loop(world, point):
    total = np.zeros(6)
    for f in world.feet:
        total = total + foot_ft_wrench(world, f, point)
    return total


def _ulps(a, b, n=4):
    """a and b equal to n units in the last place of b's largest element (rounding of the same formula)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= n * np.spacing(np.max(np.abs(b)))))


def _bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("name,cone", [("hrp2", "pyramidal"), ("talos", "pyramidal"), ("talos", "elliptic")])
def test_contact_and_ft_wrenches_are_the_loops(name, cone):
    config, world, theta0 = _world(name, cone=cone)
    h = _stand(world, theta0)
    d = world.data
    ncon, tangential = [], False
    for _ in range(20):
        rf = d.site_xpos[world.support.site].copy()
        fast, slow = measure.contact_wrenches(world, rf), contact_wrenches_loop(world, rf)
        assert list(fast) == list(slow)
        assert all(_bits(fast[k], slow[k]) for k in fast), (fast, slow)
        tangential |= any(np.any(w[:2] != 0.0) for w in fast.values())  # the contact frames' rotation exercised
        ncon.append(d.ncon)
        assert _ulps(measure.ft_wrench(world, rf), ft_wrench_loop(world, rf))
        h.run(h.sway, 0.005)  # a tick further
    assert tangential and min(ncon) > 0 and max(ncon) >= 4 * len(world.feet)


def test_sample_frames_are_the_per_frame_formulas():
    """frames_S, frames_B and vel_B of every frame, bodies and sites mixed and out of id order."""
    config, world, theta0 = _world("talos")
    frames = {"left_foot": "ifpc_ext_left_foot", "base": config.base_frame, "right_hand": "ifpc_ext_right_hand",
              "left_hand": "ifpc_ext_left_hand"}
    h = _stand(world, theta0, frames)
    m, d = world.model, world.data
    for _ in range(10):
        s = h.sample()
        st = measure.state(world)
        TB = st.base_pose
        TBinv = np.eye(4)
        TBinv[:3, :3] = TB[:3, :3].T
        TBinv[:3, 3] = -TB[:3, :3].T @ TB[:3, 3]
        vb = st.base_twist
        buf = np.zeros(6)
        assert list(s.frames_S) == list(frames)
        kinds = set()
        for name, (kind, i) in h.frames.items():
            kinds.add(kind)
            T = np.eye(4)
            xmat, xpos = (d.xmat, d.xpos) if kind == mujoco.mjtObj.mjOBJ_BODY else (d.site_xmat, d.site_xpos)
            T[:3, :3] = xmat[i].reshape(3, 3)
            T[:3, 3] = xpos[i]
            mujoco.mj_objectVelocity(m, d, kind, i, buf, 0)
            v_lin = buf[3:] - vb[:3] - _cross(vb[3:], T[:3, 3] - TB[:3, 3])
            v_ang = buf[:3] - vb[3:]
            assert _bits(s.frames_S[name], T) and _ulps(s.frames_B[name], TBinv @ T)
            assert _ulps(s.vel_B[name][:3], TB[:3, :3].T @ v_lin) and _ulps(s.vel_B[name][3:], TB[:3, :3].T @ v_ang)
        assert kinds == {mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE}
        assert np.any(s.vel_B["right_hand"] != 0.0)
        # the state's momentum and twist
        com, lin = st.com, world.mass * st.com_vel
        assert _bits(st.momentum, np.concatenate([lin, _cross(com, lin) + d.subtree_angmom[world.root_body]]))
        assert measure.tilt_deg(s.support_R) == float(np.degrees(np.arccos(np.clip(s.support_R[2, 2], -1, 1))))
        assert s.tilt_deg == measure.tilt_deg(s.support_R)
        h.run(h.sway, 0.005)


def test_log_batches_rows_as_columns():
    """Rows with changing keys (new columns appear, others go missing): the columns of a plain append per column
    with NaN for the rows that lack one, in first-appearance order, also when read between adds."""
    rng = np.random.default_rng(0)
    keys = ["t", "a", "b", "c", "d"]
    log, ref, n = Log(), {}, 0
    for k in range(60):
        row = {key: float(rng.normal()) for key in keys if key == "t" or rng.uniform() < (0.9 if k > 20 else 0.3)}
        if k % 7 == 0:
            row = dict(reversed(list(row.items())))  # the same keys in another order
        log.add(row)
        for key, v in row.items():
            ref.setdefault(key, [math.nan] * n).append(v)
        n += 1
        for col in ref.values():
            col.extend([math.nan] * (n - len(col)))
        if k % 13 == 0:
            assert log.n == n and list(log.columns) == list(ref)
    assert log.n == n and list(log.columns) == list(ref)
    for key in ref:
        assert np.array_equal(log[key], np.array(ref[key]), equal_nan=True), key
    log.columns = {"x": [1.0]}
    log.n = 1
    assert list(log.columns) == ["x"] and log["x"].tolist() == [1.0]


class _PlainController:
    """A controller without tick_packed: the policy falls back to a Reference per tick (controller_reference)."""

    def __init__(self, ctrl):
        self.ctrl = ctrl
        self.extremity_names = ctrl.extremity_names
        self.ticks = 0

    def tick(self, *a, **k):
        self.ticks += 1
        return self.ctrl.tick(*a, **k)


@pytest.mark.parametrize("name", ["paper", "talos-one-foot"])
def test_packed_references_log_what_a_reference_per_tick_logs(name):
    """The scenario policy's packed references (ifpc.runtime.references.fill_reference_table, the swing foot moved
    into B each tick) and controller_reference's Reference per tick: the same log, to the bit."""
    from ifpc.sim.scenarios import _make_controller, simulate

    plain = []

    def factory(model, sc, s0):
        plain.append(_PlainController(_make_controller(model, sc, s0)))
        return plain[-1]

    a = simulate(name, duration=0.3, settle=0.1)
    b = simulate(name, duration=0.3, settle=0.1, controller_factory=factory)
    assert a.policy._table is not None and b.policy._table is None and plain[0].ticks == a.log.n
    assert list(a.log.columns) == list(b.log.columns) and a.log.n == b.log.n == 61
    for col in a.log.columns:
        x, y = a.log.columns[col], b.log.columns[col]
        assert all((u == v) or (u != u and v != v) for u, v in zip(x, y)), col


def test_history_block_fill_is_the_ring_fill():
    """_CtrlHistory.load by slices of the buffers' block writes what the per-slot fill writes, at every cursor."""
    from ifpc.sim.harness import _CtrlHistory

    config, world, theta0 = _world("talos")
    h = _stand(world, theta0, seconds=0.05)
    hist = h._history
    assert hist is not None and hist._block is not None
    d = world.data
    rng = np.random.default_rng(2)
    cursor = hist._cursor
    slow_hist = _CtrlHistory(world.model, np.asarray(world.theta_act), hist.n, h.substeps)
    slow_hist._block = None  # the per-slot fill
    for c in range(hist.n):
        init = rng.normal(size=d.history.size)
        init[cursor::2 + 2 * hist.n][:hist.adr.size] = c  # every servo's cursor at c
        ctrl = rng.normal(size=(h.substeps, world.nj))
        d.history[:] = init
        hist.load(d, ctrl)
        fast = d.history.copy()
        d.history[:] = init
        slow_hist.load(d, ctrl)
        assert np.array_equal(d.history, fast)
        assert np.count_nonzero(fast != init) == 2 * hist.n * world.nj


@pytest.mark.parametrize("name", ["hrp2", "talos"])
def test_accel_plan_is_servo_targets(name):
    """Harness._plan_accel (the period's accel interpolation in C, ifpc_sim_accel) against servo_targets at the
    period's step times and ``target + kv/kp velocity``: the same servo controls and period end, to the bit, over
    consistent, inconsistent (frozen with a rate) and jumping references."""
    config, world, theta0 = _world(name)
    h = Harness(world, control_dt=0.005)
    h.reset(theta0)
    rng = np.random.default_rng(4)
    theta = theta0.copy()
    dtheta = np.zeros_like(theta)
    for k in range(40):
        kind = k % 4
        if kind == 0:   # consistent: theta_k = theta_{k-1} + h dtheta_k
            dtheta = dtheta + 0.005 * rng.normal(size=theta.size)
            theta = theta + 0.005 * dtheta
        elif kind == 1:  # frozen references with a rate
            pass
        elif kind == 2:  # a jump
            theta = theta + 1e-3 * rng.normal(size=theta.size)
        else:            # no rate given: the slope
            theta = theta + 1e-4 * rng.normal(size=theta.size)
        h.command(theta, None if kind == 3 else dtheta)
        pos, vel = h.servo_targets(h._taus)  # the reference formulas
        n = h.substeps
        assert _bits(h._ctrl, pos[:n] + world.kv / world.kp * vel[:n])
        assert _bits(h._end[0], pos[n]) and _bits(h._end[1], vel[n])
        if k % 5 == 0:
            h.advance()


def test_paired_tilts_are_tilt_deg():
    """measure._tilts (one arccos on the pair, Harness.sample's support and base tilts) against tilt_deg of each:
    the same numbers, near the vertical, anywhere in [-1, 1], clipped outside it, NaN."""
    rng = np.random.default_rng(5)
    c = np.concatenate([1 - 10.0 ** -rng.uniform(2, 17, 4000), rng.uniform(-1, 1, 4000), [1.0 + 1e-12, -1 - 1e-12, 0.0]])
    pairs = c.reshape(-1, 1)[: c.size // 2 * 2].reshape(-1, 2).tolist() + [[math.nan, 0.5], [0.5, math.nan]]
    for c1, c2 in pairs:
        t1, t2 = measure._tilts(c1, c2)
        R1, R2 = np.eye(3), np.eye(3)
        R1[2, 2], R2[2, 2] = c1, c2
        for t, R in ((t1, R1), (t2, R2)):
            ref = measure.tilt_deg(R)
            assert t == ref or (math.isnan(t) and math.isnan(ref)), (c1, c2)
