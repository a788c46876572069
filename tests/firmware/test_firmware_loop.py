"""examples/firmware_loop: the plain C program (CMake) that links a generated robot and the runtime
and runs a fixed-rate 5 ms loop over a controller input trace recorded from the MuJoCo harness
writes the same theta_ref, tick for tick, as the Python-driven runtime on the same trace. The walk
(talos-walk) links both support feet's instances (generated/talos_rf, generated/talos_rf_second)
into one program, which ticks the trace's instance of each tick and resets the new one at each
support exchange from the last references, as sim/walk.py does."""

from __future__ import annotations

import dataclasses
import importlib.util
import shutil
import sys

import numpy as np
import pytest
from bundled import REPO, ROBOTS

pytestmark = [pytest.mark.sim, pytest.mark.slow]

EXAMPLE = REPO / "examples" / "firmware_loop"
# case -> (scenario, generated folders of its instances, what is recorded)
# Talos one foot: the first 5 s (double support, the switch to single support at 2 s, the foot lift, the
# start of the CoM ellipse and of the hand circles); the paper scenario in full (18 s); the walk shortened
# to 2 steps (6.0 s: 1201 ticks, two support exchanges, right -> left -> right).
CASES = {
    "hrp2_sagittal": ("paper", ("hrp2_sagittal",), {"duration": None}),
    "talos_rf": ("talos-one-foot", ("talos_rf",), {"duration": 5.0}),
    "talos_walk": ("talos-walk", ("talos_rf", "talos_rf_second"), {"steps": 2}),
}


def _module():
    spec = importlib.util.spec_from_file_location("ifpc_trace", EXAMPLE / "ifpc_trace.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ifpc_trace"] = mod
    spec.loader.exec_module(mod)
    return mod


T = _module()


def _folders(case):
    return [REPO / "generated" / r for r in CASES[case][1]]


@pytest.fixture(scope="session")
def fwloop(tmp_path_factory):
    """(trace, trace path, executable) of a case: trace recorded from the harness, example built with CMake."""
    if shutil.which("cmake") is None:
        pytest.fail("cmake not found (scripts/setup.sh installs it)")
    base = tmp_path_factory.mktemp("fwloop")
    cache = {}

    def get(case):
        if case not in cache:
            scenario, _, kw = CASES[case]
            path = base / f"{case}.trace"
            tr = T.record(scenario, path, **kw)
            exe = T.build_example(_folders(case), base / f"build-{case}")
            cache[case] = (tr, path, exe)
        return cache[case]

    return get


def test_trace_roundtrip(fwloop, tmp_path):
    tr, path, _ = fwloop("hrp2_sagittal")
    back = T.Trace.read(path)
    for name in ("theta0", "dtheta0", "t", "phase", "theta", "dtheta", "base_pose", "Q", "iQ", "iiQ",
                 "ext_pose", "ext_vel", "ext_acc", "posture", "instance"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name), err_msg=name)
    assert (back.nj, back.nt, back.ne, back.dt, back.second_foot) == (tr.nj, tr.nt, tr.ne, tr.dt, tr.second_foot)
    assert back.models == tr.models == ("hrp2_sagittal",) and back.instances == 1
    assert set(back.gains) == set(tr.gains)
    for name, v in tr.gains.items():
        np.testing.assert_array_equal(back.gains[name], v, err_msg=name)
    assert tr.ticks == 3601 and back.ticks == tr.ticks
    assert [(r.tick, r.instance, r.mode) for r in back.resets] == [(0, 0, T.RESET_STATE)]


def test_walk_trace_roundtrip(fwloop):
    tr, path, _ = fwloop("talos_walk")
    back = T.Trace.read(path)
    assert back.instances == 2 and back.models == ("talos_rf", "talos_rf_second")
    assert (back.second_foot, back.second_foot1) == (tr.second_foot, tr.second_foot1)
    for name in ("t", "phase", "instance", "theta", "dtheta", "base_pose", "Q", "posture"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name), err_msg=name)
    for i in range(2):
        for name, v in tr.instance_gains(i).items():
            np.testing.assert_array_equal(back.instance_gains(i)[name], v, err_msg=f"{i} {name}")
    # the first controller from the servo angles, then two exchanges, each from the old one's last references
    assert [(r.instance, r.mode) for r in back.resets] == [(0, T.RESET_STATE), (1, T.RESET_EXCHANGE),
                                                           (0, T.RESET_EXCHANGE)]
    for a, b in zip(back.resets, tr.resets):
        assert a.tick == b.tick
        np.testing.assert_array_equal(a.theta0, b.theta0)
        np.testing.assert_array_equal(a.dtheta0, b.dtheta0)
    ticks = [r.tick for r in back.resets]
    assert np.array_equal(back.instance, np.repeat([0, 1, 0], np.diff(ticks + [back.ticks])))


def test_walk_exchange_from_recorded_state(fwloop, tmp_path):
    """The exchanges as explicit reset states (RESET_STATE with the recorded theta0, dtheta0): what the walk
    passed is exactly the clipped last references, so the C program and the replay give the same outputs."""
    tr, path, exe = fwloop("talos_walk")
    explicit = dataclasses.replace(tr, resets=[dataclasses.replace(r, mode=T.RESET_STATE) for r in tr.resets])
    p2 = tmp_path / "explicit.trace"
    explicit.write(p2)
    a = T.run_example(exe, path, tmp_path / "exchange.csv")
    b = T.run_example(exe, p2, tmp_path / "explicit.csv")
    np.testing.assert_array_equal(a["theta_ref"], b["theta_ref"])
    np.testing.assert_array_equal(T.replay(_folders("talos_walk"), explicit)[0], b["theta_ref"])


def _write_v2(tr, path):
    """The trace of one instance in the older IFPCTRC2 format (no models block, no resets table, no instance
    column)."""
    head = T.HEADER.pack(T.MAGIC_V2, tr.nj, tr.nt, tr.ne, tr.ticks, tr.second_foot, 1, 0, 0, tr.dt)
    cols = [np.asarray(getattr(tr, n), "<f8").reshape(tr.ticks, -1) for n, _ in tr._layout(2)]
    gains = [np.asarray(tr.gains[n], "<f8").reshape(-1) for n, _ in tr._gains_layout()]
    with open(path, "wb") as f:
        f.write(head.ljust(T.HEADER_SIZE, b"\0"))
        f.write(np.concatenate([tr.theta0, tr.dtheta0, *gains]).astype("<f8").tobytes())
        f.write(np.ascontiguousarray(np.concatenate(cols, axis=1)).tobytes())


def test_old_format_still_reads(fwloop, tmp_path):
    """An IFPCTRC2 trace: read by ifpc_trace.py and by the C program, the same outputs as its IFPCTRC3 form."""
    tr, path, exe = fwloop("talos_rf")
    old = tmp_path / "v2.trace"
    _write_v2(tr, old)
    back = T.Trace.read(old)
    assert back.models == () and back.instances == 1
    np.testing.assert_array_equal(back.theta, tr.theta)
    np.testing.assert_array_equal(back.instance, np.zeros(tr.ticks, dtype=int))
    n = 300
    a = T.run_example(exe, old, tmp_path / "v2.csv", ticks=n)
    b = T.run_example(exe, path, tmp_path / "v3.csv", ticks=n)
    np.testing.assert_array_equal(a["theta_ref"], b["theta_ref"])
    np.testing.assert_array_equal(a["status"], b["status"])


def test_walk_trace_needs_both_instances(fwloop, tmp_path):
    """A one-instance program refuses a walk trace (and a trace of another robot), in one line."""
    _, walk, _ = fwloop("talos_walk")
    _, _, exe_rf = fwloop("talos_rf")
    with pytest.raises(RuntimeError, match="two instances, this program was built with one"):
        T.run_example(exe_rf, walk, tmp_path / "o.csv")
    # the two-instance program built the other way round: its instance 0 is not the trace's
    swapped = T.build_example(list(reversed(_folders("talos_walk"))), tmp_path / "build-swapped")
    with pytest.raises(RuntimeError, match="instance 0 of the trace is talos_rf, built: talos_rf_second"):
        T.run_example(swapped, walk, tmp_path / "o.csv")


@pytest.mark.parametrize("case", sorted(CASES))
def test_c_loop_matches_python_runtime(case, fwloop, tmp_path):
    tr, path, exe = fwloop(case)
    py, py_status = T.replay(_folders(case), tr)
    out = T.run_example(exe, path, tmp_path / "out.csv", period_ms=0.0, repeat=3)
    assert out["theta_ref"].shape == (tr.ticks, tr.nj)
    np.testing.assert_array_equal(out["tick"], np.arange(tr.ticks))
    np.testing.assert_array_equal(out["status"], py_status)
    np.testing.assert_array_equal(out["instance"], tr.instance)
    diff = float(np.abs(out["theta_ref"] - py).max())
    assert diff <= 1e-12, f"C loop vs Python-driven runtime: max |theta_ref diff| {diff:.3e}"
    # the open-loop replay reproduces what the controllers answered inside the closed-loop run
    assert float(np.abs(out["theta_ref"] - tr.theta_ref).max()) <= 1e-12
    # a real trace: the references move and the controller computes (status >= 0) on most ticks
    assert np.ptp(out["theta_ref"], axis=0).max() > 1e-3
    assert (out["status"] >= 0).sum() >= 0.5 * tr.ticks, f"error status from tick {np.flatnonzero(out['status'] < 0)[:1]}"
    assert out["summary"]["exchanges"] == len(tr.resets) - 1
    if tr.instances > 1:  # the walk: both controllers tick, and all of its ticks compute
        assert set(np.unique(out["instance"])) == {0, 1} and out["summary"]["exchanges"] == 2
        assert (out["status"] >= 0).all()
    s = T.tick_stats(out)
    print(f"{case}: {tr.ticks} ticks, ifpc_tick best-of-3 worst {s['worst_us']:.1f} us, mean {s['mean_us']:.1f} us, "
          f"max |C - Python| {diff:.1e}")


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
    """(trace, trace path, float executable, float folders): the same trace, the example built on the
    `ifpc derive --real float` folders (CMake reads their MANIFEST.json: -DIFPC_REAL=float). The walk's
    second folder (rooted at the left foot) is derived here."""
    from ifpc.derive.codegen import write_folder
    from ifpc.derive.pipeline import derive

    base = tmp_path_factory.mktemp("fwloop-float")
    cache = {}

    def folder32(robot):
        if not robot.endswith("_second"):
            return float_folder(robot)
        dest = base / robot
        if not dest.exists():
            write_folder(derive(ROBOTS[robot.removesuffix("_second")], out=dest, real="float", support="second").files,
                         dest)
        return dest

    def get(case):
        if case not in cache:
            tr, path, _ = fwloop(case)
            folders = [folder32(r) for r in CASES[case][1]]
            cache[case] = (tr, path, T.build_example(folders, base / f"build-{case}"), folders)
        return cache[case]

    return get


# Float loop vs double loop over the recorded trace (docs/float.md, "The runtime in float"), max
# |theta_ref float - theta_ref double| over joints, rad. The replay is open loop: the references are
# integrated from themselves (integrate_measured = 0, the paper's default) while the measured state
# is the trace's, so a difference is integrated twice and never corrected. Measured:
#   first second (200 ticks)   hrp2_sagittal 3.8e-6, talos_rf 2.8e-5, talos_walk 2.7e-5
#   whole trace                hrp2_sagittal 1.1e-2 (18 s), talos_rf 2.0e-3 (5 s), talos_walk 1.0e-3 (5.9 s)
#   one tick (integrate_measured = 1: from the measured state, nothing accumulates) 1.2e-7, talos_walk 1.1e-7
# (the walk's exchanges restart the new instance from the float loop's own references, so its
# difference carries over the exchange: it neither jumps nor restarts there)
FLOAT_LOOP_BUDGET_1S = 1e-4
FLOAT_LOOP_BUDGET_TRACE = 0.1
FLOAT_TICK_BUDGET = 1e-6


@pytest.mark.parametrize("case", sorted(CASES))
def test_float_loop_matches_python_float_runtime(case, fwloop_float, tmp_path):
    """The C program in float and the Python-driven float runtime run the same C code on the same
    float32-rounded inputs: the same theta_ref, bit for bit."""
    tr, path, exe, folders = fwloop_float(case)
    py, py_status = T.replay(folders, tr)
    out = T.run_example(exe, path, tmp_path / "out.csv", period_ms=0.0)
    np.testing.assert_array_equal(out["status"], py_status)
    np.testing.assert_array_equal(out["instance"], tr.instance)
    np.testing.assert_array_equal(out["theta_ref"], py)
    # float32 values, printed exactly
    np.testing.assert_array_equal(out["theta_ref"].astype(np.float32).astype(np.float64), out["theta_ref"])


@pytest.mark.parametrize("case", sorted(CASES))
def test_float_loop_within_budget_of_double(case, fwloop, fwloop_float, tmp_path):
    tr, path, exe64 = fwloop(case)
    _, _, exe32, _ = fwloop_float(case)
    d = T.run_example(exe64, path, tmp_path / "double.csv", period_ms=0.0)
    f = T.run_example(exe32, path, tmp_path / "float.csv", period_ms=0.0)
    np.testing.assert_array_equal(f["status"] >= 0, d["status"] >= 0)
    ok = d["status"] >= 0
    diff = np.abs(f["theta_ref"] - d["theta_ref"])[ok]
    worst = float(diff.max())
    first = float(diff[:200].max())
    print(f"{case}: float vs double loop, {tr.ticks} ticks: max |theta_ref diff| first second {first:.2e} rad "
          f"({first / FLOAT_LOOP_BUDGET_1S:.2f} of the budget), whole trace {worst:.2e} rad "
          f"({worst / FLOAT_LOOP_BUDGET_TRACE:.3f} of the budget)")
    assert first <= FLOAT_LOOP_BUDGET_1S, first
    assert worst <= FLOAT_LOOP_BUDGET_TRACE, worst


@pytest.mark.parametrize("case", sorted(CASES))
def test_float_tick_within_budget_of_double(case, fwloop, fwloop_float):
    """Integrating from the measured state (integrate_measured = 1), each tick's theta_ref of the float
    runtime is within FLOAT_TICK_BUDGET of the double one's over the whole trace: no accumulation."""
    tr, _, _ = fwloop(case)
    folders32 = fwloop_float(case)[3]
    gains = [tr.gains_object(i) for i in range(tr.instances)]
    for g in gains:
        g.integrate_measured = True
    outs = [T.replay(folders, tr, gains=gains) for folders in (_folders(case), folders32)]
    np.testing.assert_array_equal(outs[0][1] >= 0, outs[1][1] >= 0)
    worst = float(np.abs(outs[0][0] - outs[1][0]).max())
    print(f"{case}: float vs double tick from the measured state: max |theta_ref diff| {worst:.2e} rad "
          f"({worst / FLOAT_TICK_BUDGET:.2f} of the budget)")
    assert worst <= FLOAT_TICK_BUDGET, worst
