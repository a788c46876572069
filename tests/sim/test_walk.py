"""`ifpc sim walk` / `talos-walk` (ifpc.sim.walk): two steps on the bundled Talos and on a config this test
writes (CI runs the full ten-step talos-walk), the log and metrics contract, and the one-line refusals."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ifpc.cli import main

pytestmark = pytest.mark.sim


#: the log.csv columns the issue spells out (a contract)
COLUMNS = ("support", "com_x", "com_y", "com_z", "zmp_x", "zmp_y", "zmp_x_ref", "zmp_y_ref", "rf_x", "rf_y", "lf_x", "lf_y")


def _run(tmp_path, capsys, *argv):
    rc = main(["sim", *map(str, argv), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    path = tmp_path / "o" / "metrics.json"
    return rc, err, json.loads(path.read_text()) if path.is_file() else None


def _log(tmp_path) -> dict[str, list[str]]:
    with open(tmp_path / "o" / "log.csv", newline="") as f:
        header, *rows = csv.reader(f)
    return {n: [r[i] for r in rows] for i, n in enumerate(header)}


@pytest.mark.slow
def test_talos_walks_two_steps(tmp_path, capsys):
    rc, err, m = _run(tmp_path, capsys, "talos-walk", "--steps", "2")
    assert rc == 0 and all(c["pass"] for c in m["checks"]), (err, m and m["checks"])
    assert not m["fell"] and m["t_fall"] is None and m["steps"] == 2 and m["exchanges"] == 2
    # N steps of length L: the CoM covers between (N - 1) L and N L
    assert 0.15 * 0.8 <= m["distance"] <= 2 * 0.15
    assert m["realtime_factor"] > 0
    log = _log(tmp_path)
    assert all(c in log for c in COLUMNS)
    assert set(log["support"]) == {"right", "left", "double"}
    # W is the right sole frame at t = 0: the right sole starts at the origin, the left one beside it
    assert abs(float(log["rf_x"][0])) < 1e-3 and abs(float(log["rf_y"][0])) < 1e-3
    assert 0.1 < float(log["lf_y"][0]) < 0.3
    # the feet end side by side one step ahead: the last step lands beside the other foot
    assert float(log["rf_x"][-1]) == pytest.approx(0.15, abs=0.01)
    assert float(log["lf_x"][-1]) == pytest.approx(0.15, abs=0.01)
    for name in ("walk_top.png", "walk_zmp.png", "report.md"):
        assert (tmp_path / "o" / name).is_file()


@pytest.mark.slow
def test_a_config_the_test_writes_walks(tmp_path, capsys, minimal_config):
    rc, err, m = _run(tmp_path, capsys, "walk", "--robot", minimal_config, "--steps", "2")
    assert rc == 0 and all(c["pass"] for c in m["checks"]), (err, m and m["checks"])
    assert m["steps"] == 2 and m["stance_slip_max"] < 0.003


@pytest.mark.slow
def test_a_config_the_test_writes_walks_ten_steps(tmp_path, capsys, minimal_config):
    """The whole default walk (10 steps of 0.15 m) on the config no scenario tunes: every check."""
    rc, err, m = _run(tmp_path, capsys, "walk", "--robot", minimal_config)
    assert rc == 0 and all(c["pass"] for c in m["checks"]), (err, m and m["checks"])
    assert m["steps"] == 10 and 9 * 0.15 * 0.8 <= m["distance"] <= 10 * 0.15


@pytest.mark.slow
def test_walk_video(tmp_path, capsys):
    """`--video` on a walk: the robot's meshes and the overlays, one frame per 40 ms."""
    rc, err, m = _run(tmp_path, capsys, "talos-walk", "--steps", "1", "--duration", "1", "--video")
    if rc == 2 and "--video:" in err:  # no offscreen rendering or encoder here (one line, tested elsewhere)
        pytest.skip(err.strip())
    assert m is not None, err
    assert (tmp_path / "o" / "video.mp4").stat().st_size > 10_000
    assert "[video.mp4](video.mp4): 26 frames at 25 fps" in (tmp_path / "o" / "report.md").read_text()  # t = 0 to 1 s


def test_walk_refuses_what_it_cannot_do(tmp_path, capsys):
    rc, err, m = _run(tmp_path, capsys, "walk", "--robot", "simple_humanoid")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "WAIST_P needs -79.6 N m at rest" in err
    rc, err, m = _run(tmp_path, capsys, "paper", "--steps", "3")
    assert rc == 2 and err.strip() == "ifpc: --steps is for a walk; scenario 'paper' is not one"
    rc, err, m = _run(tmp_path, capsys, "talos-walk", "--mode", "torque")
    assert rc == 2 and "runs in angle mode" in err
    assert main(["sim", "talos-walk", "--out", str(tmp_path / "o"), "--steps", "0"]) == 2
    assert "--steps must be" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_segments_cut_at_the_landings():
    """One segment per support, cut at every planned landing, on the foot that landed last."""
    from ifpc.conventions import Sole
    from ifpc.runtime.walking import walk
    from ifpc.sim.walk import _segments

    plan = walk(3, 0.1, 0.8, 0.3, 0.2, 0.8, Sole(0.1, -0.1, 0.05, -0.05))
    segs = _segments(plan)
    assert [s.foot for s in segs] == ["right", "left", "right", "left"]
    assert segs[0].t0 == 0.0 and segs[-1].t1 == plan.duration
    assert [s.t1 for s in segs[:-1]] == [st.t1 for st in plan.steps]
    assert all(a.t1 == b.t0 for a, b in zip(segs, segs[1:]))
    assert segs[-1].lift is None and all(s.t0 <= s.lift < s.t1 for s in segs[:-1])
    assert np.isclose(plan.duration, 2 * 2.0 + 3 * 0.8 + 2 * 0.3)
