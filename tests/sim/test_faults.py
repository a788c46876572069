"""Faults injected into the simulated robot (ifpc.sim.faults, `ifpc sim --push/--mass-error/--com-error/--delay/
--noise/--seed`): each one shows in the physics and in the log (so a flag cannot be silently ignored), bad values
are one line and exit 2, and a run that falls still writes everything and exits 1."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ifpc.cli import main
from ifpc.sim.faults import Faults, Push, PushSchedule, Sensors, parse_push
from ifpc.sim.measure import State

pytestmark = pytest.mark.sim

RUN = ("--duration", "1.5", "--quiet")      # 1.5 s of `paper` after the 0.5 s settling


def _sim(capsys, out, *argv):
    rc = main(["sim", "paper", "--out", str(out), *RUN, *map(str, argv)])
    return rc, capsys.readouterr().err


@pytest.fixture(scope="module")
def runs(tmp_path_factory, read_log):
    """`ifpc sim paper` for 1.5 s without faults and with each fault: {name: (rc, log, metrics, report, log bytes)}."""
    cases = {
        "nominal": (), "push": ("--push", "100,0,0@1.0"), "mass+": ("--mass-error", "0.1"),
        "mass-": ("--mass-error", "-0.1"), "com": ("--com-error", "0.05"), "delay": ("--delay", "2"),
        "noise1": ("--noise", "1e-3", "--seed", "1"), "noise1again": ("--noise", "1e-3", "--seed", "1"),
        "noise2": ("--noise", "1e-3", "--seed", "2"),
    }
    out = {}
    for name, argv in cases.items():
        d = tmp_path_factory.mktemp(name.replace("+", "p").replace("-", "m"))
        rc = main(["sim", "paper", "--out", str(d), *RUN, *argv])
        out[name] = (rc, read_log(d / "log.csv"), json.loads((d / "metrics.json").read_text()),
                     (d / "report.md").read_text(), (d / "log.csv").read_bytes())
    return out


def test_push_shows_in_the_measured_ground_force(runs):
    """100 N along +x on the base for 0.1 s from t = 1 s: the ground's fx changes by about -100 N during the push
    (the ground holds the robot back; measured mean -94 N: the rest accelerates the CoM), nothing before it."""
    _, a, *_ = runs["nominal"]
    rc, b, m, report, _ = runs["push"]
    t = a["t"]
    assert np.array_equal(t, b["t"])
    during = (t > 1.0 + 1e-9) & (t <= 1.1 + 1e-9)           # samples after a pushed physics step
    assert during.sum() == 20
    assert np.all(b["push_fx"][during] == 100.0) and np.all(b["push_fx"][~during] == 0.0)
    assert np.all(b["push_fz"] == 0.0) and "push_fy" not in b.columns  # planar: x and z only
    dfx = b["fx"] - a["fx"]
    assert -120.0 < np.mean(dfx[during]) < -80.0
    assert np.max(np.abs(dfx[t <= 1.0])) < 1e-6             # same run up to the push
    assert -120.0 < np.mean((b["fx_ft"] - a["fx_ft"])[during]) < -80.0  # the ankle F/T sensor sees it too
    assert m["faults"]["pushes"] == [{"force": [100.0, 0.0, 0.0], "t": 1.0, "duration": 0.1,
                                      "impulse": pytest.approx(10.0), "spec": "100,0,0@1:0.1"}]
    assert "## Faults injected" in report and "push 100,0,0@1:0.1" in report
    # the existing columns keep their order, the fault columns come at the end
    assert list(b.columns)[:len(a.columns)] == list(a.columns) and list(b.columns)[len(a.columns):] == ["push_fx", "push_fz"]


@pytest.mark.parametrize("case, ratio", [("mass+", 1.1), ("mass-", 0.9)])
def test_mass_error_scales_the_mean_vertical_force(runs, case, ratio):
    """--mass-error +-0.1: the measured mean fz is 1.1 (0.9) times the nominal one (measured 1.100002 / 0.899999)."""
    _, a, *_ = runs["nominal"]
    rc, b, m, report, _ = runs[case]
    assert np.mean(b["fz"]) / np.mean(a["fz"]) == pytest.approx(ratio, abs=2e-3)
    assert m["faults"]["mass_error"] == pytest.approx(ratio - 1) and "mass error" in report
    assert rc == 0 and not m["fell"]


def test_com_error_moves_the_measured_com_and_zmp(runs):
    """--com-error 0.05 on the 11.7 kg waist of the 58 kg robot: the total CoM and the ZMP move forward by
    0.05 * 11.7 / 58 = 10.1 mm (measured: 10.1 mm both)."""
    _, a, *_ = runs["nominal"]
    rc, b, m, report, _ = runs["com"]
    expected = 0.05 * 11.7 / 58.0
    assert np.mean(b["com_x"] - a["com_x"]) == pytest.approx(expected, rel=0.05)
    assert np.mean(b["zmp_x"] - a["zmp_x"]) == pytest.approx(expected, rel=0.05)
    assert np.mean(b["fz"]) == pytest.approx(np.mean(a["fz"]), rel=1e-3)   # same weight
    assert m["faults"]["com_error"] == 0.05 and "CoM error +0.05 m" in report


def test_delay_and_noise_change_the_log_deterministically(runs):
    _, a, *_ = runs["nominal"]
    for case in ("delay", "noise1"):
        rc, b, m, report, _ = runs[case]
        assert np.sqrt(np.mean((b["fx"] - a["fx"]) ** 2)) > 0.1, case       # the physics changed
        assert list(b.columns)[-1] == "sensed_theta_err" and np.nanmax(b["sensed_theta_err"]) > 0
    # delay: the controller saw angles 2 ticks old (its error is the motion over 10 ms), no noise
    d = runs["delay"][1]["sensed_theta_err"]
    assert d[0] == 0.0 and 0 < np.max(d) < 0.02
    # noise: the same seed gives the same log.csv, byte for byte; another seed another one
    assert runs["noise1"][4] == runs["noise1again"][4]
    assert runs["noise1"][4] != runs["noise2"][4]
    n = runs["noise1"][1]["sensed_theta_err"]
    assert 1e-3 < np.mean(n) < 5e-3                          # max over 7 joints of |N(0, 1e-3)|
    m = runs["noise1"][2]["faults"]
    assert m["noise"] == 1e-3 and m["seed"] == 1 and "backward difference" in m["velocity_rule"]
    assert "backward difference" in runs["noise1"][3]
    assert runs["delay"][2]["faults"]["delay"] == 2 and "delay 2 control periods" in runs["delay"][3]


def test_sensors_delay_and_rates_from_noisy_encoders():
    """Sensors: tick k gives the measurement of tick k - K (tick 0 before that); with noise the rate is
    (y_k - y_(k-1)) / dt of the noisy readings y, 0 at the first tick, whatever the true rate."""
    def st(k):
        return State(theta=np.full(3, float(k)), dtheta=np.full(3, 99.0), base_pose=np.eye(4) * k,
                     base_twist=np.zeros(6), com=np.zeros(3), com_vel=np.zeros(3), momentum=np.zeros(6))

    s = Sensors(0.005, delay=3)
    got = [s(st(k)).theta[0] for k in range(8)]
    assert got == [0, 0, 0, 0, 1, 2, 3, 4]
    s = Sensors(0.005, noise=0.01, seed=4)
    rng = np.random.default_rng(4)
    y = [k + rng.normal(0.0, 0.01, 3) for k in range(3)]
    out = [s(st(k)) for k in range(3)]
    assert np.allclose(out[0].theta, y[0]) and np.all(out[0].dtheta == 0.0)
    assert np.allclose(out[2].dtheta, (y[2] - y[1]) / 0.005)
    assert np.all(out[2].base_pose == st(2).base_pose)       # the IMU is exact


def test_push_schedule_impulse_is_exact():
    """A push of D s from T acts on exactly D / h physics steps of h = 0.5 ms (the step's midpoint decides)."""
    class Data:
        xfrc_applied = np.zeros((2, 6))
        time = 0.0

    p = PushSchedule([Push((10.0, 0.0, -5.0), 0.0105, 0.1)], body=1, t0=0.5, timestep=0.0005)
    d, total = Data(), np.zeros(3)
    for k in range(2000):
        d.time = 0.5 + k * 0.0005
        p.apply(d)
        total += 0.0005 * d.xfrc_applied[1, :3]
    assert np.allclose(total, [1.0, 0.0, -0.5], atol=1e-12)
    assert np.all(p.force_at(0.0104) == 0) and np.all(p.force_at(0.0105) == [10, 0, -5])


def test_parse_push():
    assert parse_push("100,0,-5@1.5") == Push((100.0, 0.0, -5.0), 1.5, 0.1)
    assert parse_push(" -3e2, 1 ,0 @ 2:0.05") == Push((-300.0, 1.0, 0.0), 2.0, 0.05)
    assert str(parse_push("1,2,3@4:0.2")) == "1,2,3@4:0.2"
    with pytest.raises(ValueError, match="--mass-error must be a finite number > -1"):
        Faults(mass_error=-1.0)


@pytest.mark.parametrize("flag, value, what", [
    ("--push", "100,0@1", "--push must be FX,FY,FZ@T[:D]"),
    ("--push", "100,0,0", "--push must be FX,FY,FZ@T[:D]"),
    ("--push", "100,0,0@1:", "--push must be FX,FY,FZ@T[:D]"),
    ("--push", "a,0,0@1", "--push FX must be a number"),
    ("--push", "nan,0,0@1", "--push FX must be a finite number"),
    ("--push", "0,0,inf@1", "--push FZ must be a finite number"),
    ("--push", "100,0,0@-1", "--push T must be a non-negative number"),
    ("--push", "100,0,0@1:0", "--push D must be a positive number"),
    ("--push", "100,0,0@1:-0.1", "--push D must be a positive number"),
    ("--mass-error", "nan", "--mass-error must be a finite number"),
    ("--mass-error", "-1", "--mass-error must be > -1"),
    ("--mass-error", "-3", "--mass-error must be > -1"),
    ("--com-error", "inf", "--com-error must be a finite number"),
    ("--delay", "-1", "--delay must be a non-negative number"),
    ("--delay", "1.5", "--delay must be an integer"),
    ("--noise", "-0.1", "--noise must be a non-negative number"),
    ("--noise", "nan", "--noise must be a finite number"),
    ("--seed", "-1", "--seed must be a non-negative number"),
])
def test_bad_fault_values_are_one_line(tmp_path, capsys, flag, value, what):
    rc, err = _sim(capsys, tmp_path / "o", f"{flag}={value}")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith(f"ifpc: {what}"), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("push, what", [
    ("0,50,0@1", "--push 0,50,0@1:0.1: scenario 'paper' is planar (x-z): FY must be 0"),
    ("50,0,0@1.5", "--push 50,0,0@1.5:0.1: starts at t = 1.5 s, at or after the end of the run (1.5 s)"),
])
def test_a_push_that_would_be_ignored_is_refused(tmp_path, capsys, push, what):
    rc, err = _sim(capsys, tmp_path / "o", "--push", push)
    assert rc == 2 and err.strip() == f"ifpc: {what}"


@pytest.mark.parametrize("scenario, argv, before", [
    ("paper", ("--push", "3000,0,0@1"), 12.0),               # before the 12-18 s window (report notes)
    ("talos-one-foot", ("--push", "0,3000,0@0.5", "--duration", "3"), 2.0),  # before the 2 s support switch
])
def test_a_run_that_falls_writes_everything_and_exits_1(tmp_path, capsys, scenario, argv, before):
    rc = main(["sim", scenario, "--out", str(tmp_path), "--quiet", *argv])
    err = capsys.readouterr().err
    assert rc == 1, err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["fell"] is True and 0.5 < m["t_fall"] < before
    assert m["stopped"] == "fell" and m["faults"]["pushes"][0]["impulse"] == pytest.approx(300.0)
    assert {"name": "did not fall", "pass": False, "value": "fell = True"} in m["checks"]
    report = (tmp_path / "report.md").read_text()
    assert f"fell | True at t = {m['t_fall']:.3f} s" in report and "stopped by the fall" in report
    for fig in ("fig7_fx.png", "fig8_fz.png", "fig10_zmp_x.png", "com_path.png", "foot_tilt_slip.png"):
        assert (tmp_path / fig).stat().st_size > 1000 and f"]({fig})" in report
    assert (tmp_path / "log.csv").stat().st_size > 1000 and (tmp_path / "joints.npz").is_file()
