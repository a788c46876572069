"""runtime/c compiled in float (-DIFPC_REAL=float) against an `ifpc derive --real float` folder:
strict warnings with gcc and clang, and the float tick's own law D21 ddtheta + vC2 = uF within the
float budget (docs/float.md, "The runtime in float")."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from ifpc.runtime.controller import Controller, Status

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-Wconversion",
          "-Wfloat-conversion", "-Wshadow", "-Werror=vla"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]
# Relative residual of D21 ddtheta + vC2 = uF in the float build (see docs/float.md). Measured worst
# over 40 random states and references: 1.9e-7 (hrp2_sagittal), 2.8e-7 (talos_rf), a few u = 6e-8;
# the budget is the float model's own budget of D21 and vC2 (1e-5, 5e-5, FLOAT_BUDGET) with margin.
FLOAT_LAW_BUDGET = 1e-4


@pytest.mark.parametrize("cc", COMPILERS)
def test_runtime_compiles_clean_in_float(cc, robot, repo, float_folder, tmp_path):
    folder = float_folder(robot)
    for src in ("ifpc.c", "ifpc_linalg.c"):
        res = subprocess.run([cc, *STRICT, "-O2", f"-DIFPC_PREFIX={robot}", f"-DIFPC_PREFIX_UC={robot.upper()}",
                              "-DIFPC_REAL=float", f"-I{folder / 'include'}", f"-I{repo / 'runtime' / 'c'}", "-c",
                              str(repo / "runtime" / "c" / src), "-o", str(tmp_path / f"{src}.o")],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"{cc} {src}:\n{res.stderr[:3000]}"


def test_runtime_refuses_a_mismatched_real_type(robot, repo, float_folder, tmp_path):
    """A float folder compiled without -DIFPC_REAL=float stops at the compile-time check."""
    folder = float_folder(robot)
    res = subprocess.run(["gcc", "-std=c99", f"-DIFPC_PREFIX={robot}", f"-DIFPC_PREFIX_UC={robot.upper()}",
                          f"-I{folder / 'include'}", f"-I{repo / 'runtime' / 'c'}", "-fsyntax-only",
                          str(repo / "runtime" / "c" / "ifpc.c")], capture_output=True, text=True)
    assert res.returncode != 0 and "ifpc_check_real_matches_folder" in res.stderr


def test_float_tick_reproduces_its_inertial_force(robot, float_folder, compiled):
    """D21 ddtheta + vC2 = uF for the float controller's ddtheta, with D21 and vC2 of the double model at
    the float32-rounded inputs, relative to the size of the terms (max |uF|, |vC2|, |D21| |ddtheta|)."""
    ctl = Controller(float_folder(robot))
    assert ctl.real == "float"
    m64 = compiled(robot)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(40):
        theta0 = np.clip(ctl.posture + rng.uniform(-0.15, 0.15, ctl.nj), ctl.theta_min, ctl.theta_max)
        dtheta0 = rng.normal(0.0, 0.5, ctl.nj)
        ctl.reset(theta0, dtheta0)
        ref = ctl.hold_reference()
        ref.Q = rng.normal(0.0, 20.0, ctl.nt)
        ref.iQ = rng.normal(0.0, 5.0, ctl.nt)
        ref.ext_acc = rng.normal(0.0, 1.0, ref.ext_acc.shape)
        theta = np.clip(theta0 + rng.normal(0.0, 0.01, ctl.nj), ctl.theta_min, ctl.theta_max)
        dtheta = dtheta0 + rng.normal(0.0, 0.1, ctl.nj)
        res = ctl.tick(theta, dtheta, ref)
        assert res.status == Status.OK, res.status
        th32, dth32 = theta.astype(np.float32).astype(float), dtheta.astype(np.float32).astype(float)
        d21, vc2 = m64.d21(th32), m64.vc2(th32, dth32)
        resid = d21 @ res.ddtheta_ref + vc2 - res.uF
        scale = max(np.abs(res.uF).max(), np.abs(vc2).max(), (np.abs(d21) @ np.abs(res.ddtheta_ref)).max())
        worst = max(worst, float(np.abs(resid).max() / scale))
    print(f"{robot}: float tick, max relative residual of D21 ddtheta + vC2 = uF: {worst:.2e}")
    assert worst <= FLOAT_LAW_BUDGET, worst
