"""examples/firmware_loop: the plain C program (CMake) that links a generated robot and the runtime
and runs a fixed-rate 5 ms loop over a controller input trace recorded from the MuJoCo harness
writes the same theta_ref, tick for tick, as the Python-driven runtime on the same trace."""

from __future__ import annotations

import importlib.util
import shutil
import sys

import numpy as np
import pytest
from bundled import REPO

pytestmark = [pytest.mark.sim, pytest.mark.slow]

EXAMPLE = REPO / "examples" / "firmware_loop"
SCENARIOS = {"hrp2_sagittal": "paper", "talos_rf": "talos-one-foot"}
# Talos: the first 5 s (double support, the switch to single support at 2 s, the foot lift, the
# start of the CoM ellipse and of the hand circles); the paper scenario in full (18 s).
DURATION = {"hrp2_sagittal": None, "talos_rf": 5.0}


def _module():
    spec = importlib.util.spec_from_file_location("ifpc_trace", EXAMPLE / "ifpc_trace.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ifpc_trace"] = mod
    spec.loader.exec_module(mod)
    return mod


T = _module()


@pytest.fixture(scope="session")
def fwloop(tmp_path_factory):
    """(trace, trace path, executable) of a robot: trace recorded from the harness, example built with CMake."""
    if shutil.which("cmake") is None:
        pytest.fail("cmake not found (scripts/setup.sh installs it)")
    base = tmp_path_factory.mktemp("fwloop")
    cache = {}

    def get(robot):
        if robot not in cache:
            path = base / f"{robot}.trace"
            tr = T.record(SCENARIOS[robot], path, duration=DURATION[robot])
            exe = T.build_example(REPO / "generated" / robot, base / f"build-{robot}")
            cache[robot] = (tr, path, exe)
        return cache[robot]

    return get


def test_trace_roundtrip(fwloop, tmp_path):
    tr, path, _ = fwloop("hrp2_sagittal")
    back = T.Trace.read(path)
    for name in ("theta0", "dtheta0", "t", "phase", "theta", "dtheta", "base_pose", "Q", "iQ", "iiQ",
                 "ext_pose", "ext_vel", "ext_acc", "posture"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name), err_msg=name)
    assert (back.nj, back.nt, back.ne, back.dt, back.second_foot) == (tr.nj, tr.nt, tr.ne, tr.dt, tr.second_foot)
    assert set(back.gains) == set(tr.gains)
    for name, v in tr.gains.items():
        np.testing.assert_array_equal(back.gains[name], v, err_msg=name)
    assert tr.ticks == 3601 and back.ticks == tr.ticks


@pytest.mark.parametrize("robot", sorted(SCENARIOS))
def test_c_loop_matches_python_runtime(robot, fwloop, tmp_path):
    tr, path, exe = fwloop(robot)
    py, py_status = T.replay(REPO / "generated" / robot, tr)
    out = T.run_example(exe, path, tmp_path / "out.csv", period_ms=0.0, repeat=3)
    assert out["theta_ref"].shape == (tr.ticks, tr.nj)
    np.testing.assert_array_equal(out["tick"], np.arange(tr.ticks))
    np.testing.assert_array_equal(out["status"], py_status)
    diff = float(np.abs(out["theta_ref"] - py).max())
    assert diff <= 1e-12, f"C loop vs Python-driven runtime: max |theta_ref diff| {diff:.3e}"
    # the open-loop replay reproduces what the controller answered inside the closed-loop run
    assert float(np.abs(out["theta_ref"] - tr.theta_ref).max()) <= 1e-12
    # a real trace: the references move and the controller computes (status >= 0) on most ticks
    assert np.ptp(out["theta_ref"], axis=0).max() > 1e-3
    assert (out["status"] >= 0).sum() >= 0.5 * tr.ticks, f"error status from tick {np.flatnonzero(out['status'] < 0)[:1]}"
    s = T.tick_stats(out)
    print(f"{robot}: {tr.ticks} ticks, ifpc_tick best-of-3 worst {s['worst_us']:.1f} us, mean {s['mean_us']:.1f} us")


def test_fixed_rate_loop_keeps_the_period(fwloop, tmp_path):
    tr, path, exe = fwloop("hrp2_sagittal")
    n = 100
    paced = T.run_example(exe, path, tmp_path / "paced.csv", period_ms=5.0, ticks=n)
    fast = T.run_example(exe, path, tmp_path / "fast.csv", period_ms=0.0, ticks=n)
    np.testing.assert_array_equal(paced["theta_ref"], fast["theta_ref"])
    wall = paced["summary"]["wall_s"]
    assert n * 0.005 - 0.001 <= wall <= n * 0.005 + 0.5, wall
    assert fast["summary"]["wall_s"] < 0.5 * wall


@pytest.fixture(scope="session")
def fwloop_float(fwloop, float_folder, tmp_path_factory):
    """(trace, trace path, float executable, float folder): the same trace, the example built on the
    `ifpc derive --real float` folder (CMake reads its MANIFEST.json: -DIFPC_REAL=float)."""
    base = tmp_path_factory.mktemp("fwloop-float")
    cache = {}

    def get(robot):
        if robot not in cache:
            tr, path, _ = fwloop(robot)
            folder = float_folder(robot)
            cache[robot] = (tr, path, T.build_example(folder, base / f"build-{robot}"), folder)
        return cache[robot]

    return get


# Float loop vs double loop over the recorded trace (docs/float.md, "The runtime in float"), max
# |theta_ref float - theta_ref double| over joints, rad. The replay is open loop: the references are
# integrated from themselves (integrate_measured = 0, the paper's default) while the measured state
# is the trace's, so a difference is integrated twice and never corrected. Measured:
#   first second (200 ticks)   hrp2_sagittal 5.3e-6, talos_rf 1.3e-5
#   whole trace                hrp2_sagittal 2.9e-2 (18 s), talos_rf 5.0e-4 (5 s)
#   one tick (integrate_measured = 1: from the measured state, nothing accumulates) 1.2e-7 both
FLOAT_LOOP_BUDGET_1S = 1e-4
FLOAT_LOOP_BUDGET_TRACE = 0.1
FLOAT_TICK_BUDGET = 1e-6


@pytest.mark.parametrize("robot", sorted(SCENARIOS))
def test_float_loop_matches_python_float_runtime(robot, fwloop_float, tmp_path):
    """The C program in float and the Python-driven float runtime run the same C code on the same
    float32-rounded inputs: the same theta_ref, bit for bit."""
    tr, path, exe, folder = fwloop_float(robot)
    py, py_status = T.replay(folder, tr)
    out = T.run_example(exe, path, tmp_path / "out.csv", period_ms=0.0)
    np.testing.assert_array_equal(out["status"], py_status)
    np.testing.assert_array_equal(out["theta_ref"], py)
    # float32 values, printed exactly
    np.testing.assert_array_equal(out["theta_ref"].astype(np.float32).astype(np.float64), out["theta_ref"])


@pytest.mark.parametrize("robot", sorted(SCENARIOS))
def test_float_loop_within_budget_of_double(robot, fwloop, fwloop_float, tmp_path):
    tr, path, exe64 = fwloop(robot)
    _, _, exe32, _ = fwloop_float(robot)
    d = T.run_example(exe64, path, tmp_path / "double.csv", period_ms=0.0)
    f = T.run_example(exe32, path, tmp_path / "float.csv", period_ms=0.0)
    np.testing.assert_array_equal(f["status"] >= 0, d["status"] >= 0)
    ok = d["status"] >= 0
    diff = np.abs(f["theta_ref"] - d["theta_ref"])[ok]
    worst = float(diff.max())
    first = float(diff[:200].max())
    print(f"{robot}: float vs double loop, {tr.ticks} ticks: max |theta_ref diff| first second {first:.2e} rad, "
          f"whole trace {worst:.2e} rad")
    assert first <= FLOAT_LOOP_BUDGET_1S, first
    assert worst <= FLOAT_LOOP_BUDGET_TRACE, worst


@pytest.mark.parametrize("robot", sorted(SCENARIOS))
def test_float_tick_within_budget_of_double(robot, fwloop, fwloop_float):
    """Integrating from the measured state (integrate_measured = 1), each tick's theta_ref of the float
    runtime is within FLOAT_TICK_BUDGET of the double one's over the whole trace: no accumulation."""
    from ifpc.runtime.controller import Controller

    tr, _, _ = fwloop(robot)
    folder32 = fwloop_float(robot)[3]
    g = tr.gains_object()
    g.integrate_measured = True
    outs = []
    for folder in (REPO / "generated" / robot, folder32):
        c = Controller(folder, tr.dt, gains=g, second_foot=None if tr.second_foot < 0 else tr.second_foot)
        c.reset(tr.theta0, tr.dtheta0)
        outs.append(np.array([c.tick(tr.theta[k], tr.dtheta[k], tr.reference(k), base_pose=tr.base_pose[k]).theta_ref
                              for k in range(tr.ticks)]))
    worst = float(np.abs(outs[0] - outs[1]).max())
    print(f"{robot}: float vs double tick from the measured state: max |theta_ref diff| {worst:.2e} rad")
    assert worst <= FLOAT_TICK_BUDGET, worst
