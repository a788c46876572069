"""ifpc.sim.native: the C measurement's layout, its checks of the plan, and its wrenches about another point
against the closed-form move of a wrench (the values themselves: tests/sim/test_sample_exact.py)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from ifpc import bundled
from ifpc.derive.config import load_config
from ifpc.runtime import build, load
from ifpc.sim import native
from ifpc.sim.harness import Harness, posture_hold
from ifpc.sim.world import WorldOptions, build_world

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def talos():
    config = load_config(bundled.config_path("talos_rf"))
    gen = load(bundled.generated_folder("talos_rf"))
    theta0 = np.array([config.posture.get(n, 0.0) for n in gen.joint_names])
    world = build_world(config, gen.joint_names, options=WorldOptions(feet=("right_sole_link", "left_sole_link")),
                        posture=theta0)
    h = Harness(world, control_dt=0.005, frames={"left_hand": "ifpc_ext_left_hand"})
    h.reset(theta0)
    h.run(posture_hold(theta0), 0.1)
    return world, h


@pytest.mark.parametrize("nj,nf,nk", [(0, 1, 0), (14, 1, 1), (30, 2, 3), (60, 2, 0)])
def test_size_is_the_python_layout(nj, nf, nk):
    head = sum(nj if n == "nj" else n for _, n in native.HEAD)
    per_foot, per_frame = sum(n for _, n in native.FOOT), sum(n for _, n in native.FRAME)
    assert native.library().ifpc_sim_size(nj, nf, nk) == head + nf * per_foot + nk * per_frame


def test_wrench_about_another_point_is_the_moved_wrench(talos):
    world, _ = talos
    p = native.plan(world)
    at_rf = native.sample(world, p)
    rf = p.field(at_rf, "rf")
    point = rf + np.array([0.1, -0.05, 0.2])
    at_point = native.sample(world, p, point)
    for name in ("wrench", "wrench_ft"):
        w, w2 = p.field(at_rf, name), p.field(at_point, name)
        assert w[2] > 500.0  # standing: the weight on the feet
        assert np.array_equal(w2[:3], w[:3])
        # t_point = t_rf + (rf - point) x f
        assert np.allclose(w2[3:], w[3:] + np.cross(rf - point, w[:3]), rtol=0, atol=1e-9)
    assert np.array_equal(p.field(at_point, "com"), p.field(at_rf, "com"))


def test_a_plan_naming_a_missing_object_writes_nothing(talos):
    world, h = talos
    p = native.plan(world, h.frames)
    out_ok = native.sample(world, p)
    # ifpc_sim.h's integer plan: the support site at 6, the first qpos address at 7, the last frame's id last
    for where, value in ((7, world.model.nq), (6, world.model.nsite), (len(p.ip) - 1, world.model.nsite)):
        ip = p.ip.copy()
        ip[where] = value
        bad = native._plan(p.model, ip, p.dp, p.size, p.head, p.foot_base, p.frame_base, p.nf, p.nk)
        with pytest.raises(ValueError, match="names an object the model does not have"):
            native.sample(world, bad)
    assert np.array_equal(native.sample(world, p), out_ok)  # nothing moved between the calls


def test_a_pickled_plan_samples_what_the_plan_samples(talos):
    """A world with its plan pickled together (as a process pool would send it): the copy's own addresses."""
    import pickle

    world, h = talos
    p = native.plan(world, h.frames)
    world2, p2 = pickle.loads(pickle.dumps((world, p)))
    assert p2.addr != p.addr and p2.addr == (p2.ip.ctypes.data, p2.dp.ctypes.data)
    assert np.array_equal(native.sample(world2, p2), native.sample(world, p))


def test_a_plan_of_another_model_is_refused(talos):
    world, _ = talos
    other = build_world(world.config, world.joint_names, options=WorldOptions(feet=("right_sole_link",)))
    with pytest.raises(ValueError, match="another model"):
        native.sample(other, native.plan(world))
    with pytest.raises(ValueError, match="3 coordinates"):
        native.sample(world, native.plan(world), point=[0.0, 1.0])


@pytest.mark.parametrize("cc", [c for c in ("gcc", "clang") if shutil.which(c)])
def test_compiles_clean_with_both_compilers(cc, tmp_path):
    """sim/c under the host flags with either compiler (mujoco's C11 headers as system headers), the header as C++."""
    inc = ["-isystem", str(native.MUJOCO / "include"), f"-I{native.C}"]
    for src in native.C.glob("*.c"):
        subprocess.run([cc, *build.CFLAGS, *inc, "-c", str(src), "-o", str(tmp_path / "x.o")], check=True,
                       capture_output=True)
    cxx = {"gcc": "g++", "clang": "clang++"}[cc]
    if shutil.which(cxx):
        probe = tmp_path / "probe.cpp"
        probe.write_text('#include "ifpc_sim.h"\nint main() { return ifpc_sim_size(1, 1, 0) > 0 ? 0 : 1; }\n')
        subprocess.run([cxx, "-std=c++17", "-Wall", "-Wextra", "-Werror", *inc, "-fsyntax-only", str(probe)], check=True,
                       capture_output=True)
