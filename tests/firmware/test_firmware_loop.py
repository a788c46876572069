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


@pytest.mark.parametrize("robot", sorted(SCENARIOS))
def test_float_build(robot):
    text = (REPO / "runtime" / "c" / "ifpc.c").read_text()
    if "ifpc_check_real_is_double" in text:
        pytest.skip("runtime/c is double-only (ifpc.c: ifpc_check_real_is_double): no float build of the loop yet")
    pytest.skip("runtime/c accepts float folders now, but the float comparison of the loop is not written yet")
