"""Feasibility of reference motions (ifpc.runtime.feasibility, eq. 6-10), kinematic reach and `ifpc check-motion`."""

from __future__ import annotations

import numpy as np
import pytest

from ifpc import registry
from ifpc.cli import main
from ifpc.conventions import PLANAR_ROWS, Sole, convex_hull, polygon_margin
from ifpc.runtime.curves import Constant, Ellipse
from ifpc.runtime.feasibility import check_motion, check_reach, check_wrenches, support_polygon
from ifpc.runtime.planning import scenario
from ifpc.runtime.references import Scenario

G = 9.81
SOLE = Sole(x_front=0.135, x_back=-0.105, y_left=0.0685, y_right=-0.0685)


def planar_to_6d(Q3: np.ndarray) -> np.ndarray:
    """Rows (x, z, pitch) (..., 3) placed in 6D (..., 6), zero elsewhere."""
    Q3 = np.asarray(Q3, dtype=float)
    out = np.zeros(Q3.shape[:-1] + (6,))
    out[..., list(PLANAR_ROWS)] = Q3
    return out


def _custom(com, *, planar=False, mass=50.0, phases=((0.0, "single"),)):
    return Scenario(name="custom", robot="none", duration=4.0, dt=0.005, mass=mass, planar=planar,
                    com=com, extremities={}, phases=phases, sole=SOLE)


# ----------------------------------------------------------------------------- geometry
def test_polygon_margin_signed_distance():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    m = polygon_margin(square, np.array([[0.5, 0.5], [0.9, 0.5], [1.5, 0.5], [2.0, 2.0], [0.5, -0.25]]))
    np.testing.assert_allclose(m, [0.5, 0.1, -0.5, -np.sqrt(2), -0.25])


def test_convex_hull_of_two_soles():
    a = SOLE.corners()
    b = a + [0.0, 0.2]
    hull = convex_hull(np.vstack([a, b]))
    assert len(hull) == 4
    # CCW, and every corner inside or on it
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx((0.135 + 0.105) * (0.2 + 2 * 0.0685))
    assert np.all(polygon_margin(hull, np.vstack([a, b])) >= -1e-15)


def test_talos_double_support_polygon(scenarios):
    sc = scenarios["talos-one-foot"]
    single, double = support_polygon(sc, "single"), support_polygon(sc, "double")
    assert polygon_margin(single, [[0.0, 0.17]])[0] < 0      # the left foot is not under the right sole
    assert polygon_margin(double, [[0.0, 0.17]])[0] > 0.05   # but inside the hull of both
    assert polygon_margin(double, [[0.0, 0.085]])[0] == pytest.approx(0.105, abs=2e-3)


# ----------------------------------------------------------------------------- infeasible references
def test_zmp_outside_the_foot_is_infeasible_with_the_right_margin():
    """CoM at 0.8 m accelerating forward at 0.25 g: the ZMP is 0.2 m behind RF, 0.095 m past the heel."""
    m, z, a = 50.0, 0.8, 0.25 * G
    f = m * np.array([a, 0.0, G])
    tau = np.cross([0.0, 0.0, z], f)
    Q = np.tile(np.concatenate([f, tau]), (3, 1))
    rep = check_wrenches("hand-built", [0.0, 1.0, 2.0], Q, ["single"] * 3, {"single": SOLE.corners()})
    np.testing.assert_allclose(rep.zmp[0], [-0.2, 0.0], atol=1e-15)
    assert rep.zmp_margin[0] == pytest.approx(-0.2 - SOLE.x_back)   # -0.095
    assert not rep.feasible and rep.violations() == ["zmp_margin"]
    assert rep.fz[0] > 0 and rep.friction_margin[0] > 0
    # planar rows (x, z, pitch) give the same ZMP margin on [x_back, x_front]
    rep2 = check_wrenches("planar", [0.0], planar_to_6d(Q[:1, [0, 2, 4]]), ["single"], {"single": SOLE.corners()},
                          planar=True)
    assert rep2.zmp_margin[0] == pytest.approx(-0.095)


def test_large_com_swing_pushes_the_zmp_out():
    sc = _custom(Constant((0.0, 0.0, 0.8)) + Ellipse(u=(0.1, 0, 0), v=(0, 0, 0), period=1.0, t0=0.0, ramp_in=1.0))
    rep = check_motion(sc)
    assert not rep.feasible
    worst, _ = rep.worst()["zmp_margin"]
    # steady swing: |x_zmp| = 0.1 (1 + z w^2 / g) = 0.42 m, past the heel (-0.105) by > 0.3 m
    assert worst < -0.3
    steady = (rep.t >= 1.0)
    assert rep.zmp[steady, 0].max() == pytest.approx(0.1 * (1 + 0.8 * (2 * np.pi) ** 2 / G), rel=1e-3)
    assert rep.worst()["fz"][0] > 0


def test_falling_faster_than_gravity_is_infeasible():
    """ddz < -g: f_z < 0 (eq. 9)."""
    sc = _custom(Constant((0.0, 0.0, 0.8)) + Ellipse(u=(0, 0, 0), v=(0, 0, 0.05), period=0.4, t0=0.0, ramp_in=0.4))
    rep = check_motion(sc)
    fz, _ = rep.worst()["fz"]
    assert fz == pytest.approx(sc.mass * (G - 0.05 * (2 * np.pi / 0.4) ** 2), rel=1e-3)
    assert fz < 0
    assert "fz" in rep.violations() and not rep.feasible


def test_friction_margin_sign():
    sc = _custom(Constant((0.0, 0.0, 0.8)) + Ellipse(u=(0.02, 0, 0), v=(0, 0, 0), period=2.0, t0=0.0, ramp_in=2.0))
    assert check_motion(sc, mu=1.0).feasible
    rep = check_motion(sc, mu=0.001)
    assert rep.violations() == ["friction_margin"]
    i = int(np.argmin(rep.friction_margin))
    t = rep.t[i]
    acc = sc.com_derivs(t)[2, 0]
    assert rep.friction_margin[i] == pytest.approx(0.001 * sc.mass * (G + acc[2]) - sc.mass * abs(acc[0]))


def test_bad_mu():
    with pytest.raises(ValueError, match="mu"):
        check_wrenches("x", [0.0], np.zeros((1, 6)), ["single"], {"single": SOLE.corners()}, mu=0.0)


# ----------------------------------------------------------------------------- bundled scenarios
@pytest.mark.parametrize("name", sorted(registry.robots()))
def test_bundled_scenarios_are_feasible(scenarios, name):
    rep = check_motion(scenarios[name], mu=1.0)
    assert rep.feasible, rep.worst()
    assert rep.worst()["zmp_margin"][0] > 0.05
    if name == "paper":
        peak, _ = rep.peak_zmp((2.0, 10.0))
        x0 = abs(scenarios[name].sample(0.0).com[0])   # the swing is about the initial CoM, 3 mm from RF
        assert 0.044 < peak - x0 < 0.047   # ~4.5 cm, not Fig. 10's 3.5 cm
    else:
        assert set(rep.phase.tolist()) == {"single", "double"}
        assert rep.worst("single")["zmp_margin"][0] == pytest.approx(0.065, abs=1e-6)


# ----------------------------------------------------------------------------- CLI
def test_cli_feasible(capsys):
    assert main(["check-motion", "paper"]) == 0
    out = capsys.readouterr().out
    assert "peak desired |ZMP - RF|" in out and out.strip().endswith("feasible")
    assert main(["check-motion", "talos-one-foot"]) == 0


@pytest.mark.parametrize("opts", [["--mu", "0.01"], ["--scale", "3"]])
def test_cli_infeasible(capsys, opts):
    assert main(["check-motion", "paper", *opts]) == 1
    assert "infeasible" in capsys.readouterr().out


def test_cli_csv(tmp_path, capsys):
    path = tmp_path / "m.csv"
    assert main(["check-motion", "paper", "--dt", "0.05", "--csv", str(path)]) == 0
    lines = path.read_text().splitlines()
    assert lines[0].startswith("t,phase,zmp_x") and len(lines) == 1 + 361


@pytest.mark.parametrize("argv, msg", [
    (["check-motion", "dance"], "unknown scenario 'dance' (valid: one-foot, paper, talos-one-foot, talos-walk, walk)"),
    (["check-motion", "paper", "--mu", "-1"], "--mu must be a positive number"),
    (["check-motion", "paper", "--folder", "/nonexistent"], "no MANIFEST.json"),
])
def test_cli_bad_input(capsys, argv, msg):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and msg in err and err.startswith("ifpc: ")


# ----------------------------------------------------------------------------- kinematic reach
HIP_KNEE_ANKLE = [-0.453786, 0.872665, -0.418879]


def test_joint_limits_from_the_manifest(compiled):
    """check_reach and plan_posture read the joint limits from the folder's typed manifest."""
    robot = compiled("hrp2_sagittal").manifest.robot
    lo, hi = robot.theta_min, robot.theta_max
    np.testing.assert_allclose(lo, [-2.2, 0.0, -1.3, -0.5, -3.1, -2.4])
    np.testing.assert_allclose(hi, [1.0, 2.6, 0.8, 1.3, 1.0, 0.1])


def test_hand_circle_reach_depends_on_the_arm_posture(compiled):
    """The sagittal hand chain (chest, shoulder, elbow) has as many joints as task rows, so its IK
    is the path any controller follows. With the upper arm 15 deg forward it lies nearly along the
    chest-shoulder link (near singular) and the 5 cm circle drives the chest past its -0.5 rad
    limit at ~5.2 s; with the upper arm ~46 deg forward the circle stays 0.24 rad inside."""
    m = compiled("hrp2_sagittal")
    near_singular = check_reach(scenario("paper", m, theta0=np.array(HIP_KNEE_ANKLE + [0.0, -0.2618, -0.5236])), m)
    assert not near_singular.feasible
    t, joint = near_singular.first_violation()
    assert joint == "chest" and 5.0 < t < 5.4
    ok = check_reach(scenario("paper", m, theta0=np.array(HIP_KNEE_ANKLE + [0.0, -0.8, -0.5236])), m)
    assert ok.feasible and ok.first_violation() is None
    assert ok.worst()["joint_margin"][0] > 0.2
    assert ok.worst()["residual"][0] < 1e-9


def test_talos_hands_reachable(scenarios, compiled):
    rep = check_reach(scenarios["talos-one-foot"], compiled("talos_rf"), dt=0.05)
    assert rep.extremities == ("right_hand", "left_hand")
    assert rep.feasible and rep.worst()["joint_margin"][0] > 0.1
