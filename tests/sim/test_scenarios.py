"""Closed-loop scenarios (ifpc.sim.scenarios, `ifpc sim`): shortened runs of `paper` and `talos-one-foot`
with the IFPC controller, the files they write, and the one-line errors for bad input."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from ifpc.cli import main
from ifpc.sim.scenarios import ScenarioError, prepare, run_scenario

pytestmark = pytest.mark.sim


def _cli(capsys, *argv):
    rc = main(["sim", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


# ----------------------------------------------------------------------------- bad input


def test_unknown_scenario(tmp_path, capsys):
    rc, out, err = _cli(capsys, "dance", "--out", tmp_path / "o")
    assert rc == 2 and err.strip() == "ifpc: unknown scenario 'dance' (valid: one-foot, paper, talos-one-foot, talos-walk, walk)"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, what", [
    (("--scale", "5"), "ZMP outside the support polygon"),
    (("--mu", "0.01"), "friction cone exceeded (mu = 0.01)"),
])
def test_infeasible_reference_stops_before_simulating(tmp_path, capsys, args, what):
    rc, out, err = _cli(capsys, "paper", "--out", tmp_path / "o", *args)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("ifpc: infeasible reference for scenario 'paper': ") and what in err
    assert not (tmp_path / "o").exists()


def test_robot_without_what_the_scenario_needs(tmp_path, capsys):
    from ifpc.runtime.planning import generated_folder

    rc, out, err = _cli(capsys, "paper", "--out", tmp_path / "o", "--folder", generated_folder("talos-one-foot"))
    assert rc == 2 and err.strip() == "ifpc: scenario 'paper' needs a planar robot; talos_rf is 3D"
    with pytest.raises(ScenarioError, match="posture override: no joint 'wrist'"):
        prepare("paper", posture={"wrist": 0.0})


@pytest.mark.parametrize("flag, value", [("--duration", "-1"), ("--duration", "nan"), ("--settle", "-2")])
def test_bad_numbers(tmp_path, capsys, flag, value):
    rc, out, err = _cli(capsys, "paper", "--out", tmp_path / "o", flag, value)
    assert rc == 2 and err.startswith(f"ifpc: {flag} must be") and len(err.strip().splitlines()) == 1


def test_video_without_encoder_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails as if not installed
    rc, out, err = _cli(capsys, "paper", "--out", tmp_path / "o", "--duration", "0.1", "--video", "--quiet")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "imageio-ffmpeg" in err
    assert not (tmp_path / "o" / "log.csv").exists()


def test_video_is_an_mp4_with_the_overlay(tmp_path, capsys):
    """`ifpc sim paper --video`: 0.3 s at 25 fps is 8 frames (t = 0, 0.04, ..., 0.28) of 640 x 480,
    H.264, readable back, of a lit scene (not blank) with the red ground-force arrow and ZMP drawn."""
    imageio = pytest.importorskip("imageio")
    rc, out, err = _cli(capsys, "paper", "--out", tmp_path, "--duration", "0.3", "--video", "--quiet")
    assert rc == 0, err
    path = tmp_path / "video.mp4"
    assert path.stat().st_size > 5000
    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        assert reader.get_meta_data()["codec"] == "h264" and reader.get_meta_data()["fps"] == 25.0
        frames = np.array([f for f in reader])
    finally:
        reader.close()
    assert frames.shape == (8, 480, 640, 3)
    assert frames.std() > 10.0                               # a rendered scene, not a constant image
    r, g, b = (frames[..., i].astype(int) for i in range(3))
    red = (r > 150) & (g < 80) & (b < 80)                   # the force arrow and the measured ZMP
    assert red.sum(axis=(1, 2)).min() > 50
    assert "[video.mp4](video.mp4): 8 frames at 25 fps" in (tmp_path / "report.md").read_text()


# ----------------------------------------------------------------------------- shortened runs


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return run_scenario("paper", out, duration=2.5, progress=False)


def test_paper_short_run_tracks_and_stays_flat(paper_run):
    m = paper_run.metrics
    assert not m["fell"]
    assert m["foot_tilt_max_deg"]["value"] < 0.5
    assert m["foot_slip_max"]["value"] < 1e-3
    assert m["zmp_margin_min"]["value"] >= 0.02
    tr = m["tracking"]
    w = "0-12 s"
    assert tr["fz"][w]["rms"] < 3.0 and tr["fx"][w]["rms"] < 3.0 and tr["ty"][w]["rms"] < 3.0
    assert tr["zmp_x"][w]["rms"] < 5e-3
    assert tr["com_x"][w]["max"] < 2e-3 and tr["com_z"][w]["max"] < 2e-3
    # the measured ZMP follows the desired one, which swings ~4.5 cm at full amplitude (t = 2.5 s: a peak)
    assert 0.035 < m["zmp_peak_ref"]["value"] < 0.05
    assert abs(m["zmp_peak"]["value"] - m["zmp_peak_ref"]["value"]) < 5e-3
    assert m["realtime_factor"] > 1.0
    assert all(ok for _, ok, _ in paper_run.checks)


def test_paper_outputs(paper_run, read_log):
    out = paper_run.out
    log = read_log(out / "log.csv")
    for col in ("t", "com_x_ref", "com_x", "com_z_ref", "com_z", "fx_ref", "fx", "fz_ref", "fz", "ty_ref", "ty",
                "zmp_x_ref", "zmp_x", "hand_x_ref", "hand_x", "hand_z_ref", "hand_z", "foot_tilt_deg", "status"):
        assert col in log.columns, col
    t = log["t"]
    assert np.allclose(np.diff(t), 0.005, atol=1e-9) and abs(t[-1] - 2.5) < 1e-9
    m = json.loads((out / "metrics.json").read_text())
    for key in ("zmp_peak", "zmp_peak_ref", "zmp_margin_min", "foot_tilt_max_deg", "foot_slip_max", "fell",
                "wall_time", "tracking", "checks"):
        assert key in m, key
    assert set(m["tracking"]["fz"]) >= {"0-12 s", "unit"}
    report = (out / "report.md").read_text()
    for fig in ("fig5_hand_z.png", "fig6_hand_vz.png", "fig7_fx.png", "fig8_fz.png", "fig9_ty.png",
                "fig10_zmp_x.png", "com_path.png"):
        assert (out / fig).stat().st_size > 1000
        assert f"]({fig})" in report
    assert "3.5 cm" in report


def test_talos_short_run_switches_to_one_foot(tmp_path, read_log):
    # 3.2 s: double support, the switch at 2 s, the left foot up by 3 s
    res = run_scenario("talos-one-foot", tmp_path, duration=3.2, progress=False)
    m = res.metrics
    assert not m["fell"]
    assert m["foot_tilt_max_deg"]["value"] < 1.0
    assert m["zmp_margin_min"]["value"] > 0.01
    assert m["switch_dtheta_ref_max_near"] <= 2.0 * m["switch_dtheta_ref_max_around"] + 0.05
    assert m["left_foot_err_max"] < 0.01
    log = read_log(tmp_path / "log.csv")
    lift = log["left_foot_z"][log["t"] >= 3.0]
    assert np.all(lift > 0.04)                       # the lifted foot is up ~5 cm
    assert np.all(log["fz_foot1"][log["t"] >= 2.3] < 1e-6)  # and off the ground
    for col in ("com_y", "zmp_y_ref", "zmp_y", "fy", "tx", "tz"):
        assert col in log.columns
    assert all(ok for _, ok, _ in res.checks)
