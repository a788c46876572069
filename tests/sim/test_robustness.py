"""The robustness campaign (ifpc.sim.robustness, `ifpc robustness`): the bisection on its own, a tiny campaign
end to end through the command in local processes and on a Dask LocalCluster bound to 127.0.0.1, and the
one-line errors."""

from __future__ import annotations

import json
import sys

import pytest

from ifpc.cli import main
from ifpc.sim import robustness
from ifpc.sim.robustness import Axis, Bisection, Plan

pytestmark = pytest.mark.sim


def _search(axis, threshold):
    """Bisect against a fake robot that falls above ``threshold``; (result, probed magnitudes)."""
    b = Bisection(axis)
    while (x := b.next()) is not None:
        b.record(x, {"fell": x > threshold, "t_fall": None, "wall": 0.0})
    return b.result(), [p["x"] for p in b.probes]


@pytest.mark.parametrize("threshold", [0.0, 3.7, 57.9])
def test_linear_bisection_brackets_the_threshold(threshold):
    axis = Axis("a", "a", "push", "N s", hi=58.0, tol=0.58, scale="linear", duration=1.0)
    res, xs = _search(axis, threshold)
    assert xs[0] == 58.0 and not res["whole_range"]
    assert res["survived"] <= threshold < res["fell"] and res["fell"] - res["survived"] <= 0.58
    assert len(xs) == 8                                      # the bound, then 7 halvings of 58 down to < 0.58


def test_integer_log_and_whole_range_searches():
    delay = Axis("d", "d", "delay", "periods", hi=40, tol=1, scale="int", duration=1.0)
    res, xs = _search(delay, 15)
    assert (res["survived"], res["fell"]) == (15, 16) and all(float(x).is_integer() for x in xs)
    noise = Axis("n", "n", "noise", "rad", hi=0.1, tol=1.1, scale="log", duration=1.0, lo=1e-5)
    res, xs = _search(noise, 5.6e-3)
    assert xs[:2] == [0.1, 1e-5] and res["survived"] <= 5.6e-3 < res["fell"] <= 1.1 * res["survived"]
    res, xs = _search(noise, 1e-6)                           # falls even at the floor
    assert xs == [0.1, 1e-5] and res["survived"] is None and res["fell"] == 1e-5
    res, xs = _search(delay, 100)                            # survives the bound: one probe
    assert xs == [40] and res["whole_range"] and res["survived"] == 40 and res["fell"] is None


def test_the_planned_axes():
    """paper (planar): +-x pushes at three moments (quick: the first); talos: +-x and +-y."""
    full = robustness.axes(robustness.plan("paper"), mass=58.0, planar=True, duration=18.0)
    keys = [a.key for a in full]
    assert keys == ["push+x@3", "push-x@3", "push+x@7", "push-x@7", "push+x@14", "push-x@14", "mass+", "mass-",
                    "com+x", "com-x", "delay", "noise"]
    assert full[0].duration == 7.1 and full[-1].duration == 18.0 and full[4].duration == 18.0
    f = full[1].faults(29.0).pushes[0]
    assert f.force == (-290.0, 0.0, 0.0) and (f.t, f.duration) == (3.0, 0.1)
    assert full[7].faults(0.5).mass_error == -0.5 and full[9].faults(0.1).com_error == -0.1
    quick = robustness.axes(robustness.plan("talos-one-foot", quick=True), mass=90.3, planar=False,
                            duration=18.0)
    assert [a.key for a in quick][:4] == ["push+x@1", "push-x@1", "push+y@1", "push-y@1"]
    assert all(a.duration == 4.0 for a in quick[4:])


TINY = Plan(moments=(3.0,), recovery=1.0, static_duration=2.0, push_tol_dv=0.25, delay_max=24,
            only=("push", "delay"))


def test_tiny_campaign_end_to_end(tmp_path, capsys, monkeypatch):
    """`ifpc robustness paper` (a tiny plan: +-x pushes at 3 s, the delay) in 2 local processes: the files, an
    IFPC and a baseline column in every table, and the baseline immune to the delay it never reads."""
    monkeypatch.setattr(robustness, "plan", lambda scenario, quick=False: TINY)
    rc = main(["robustness", "paper", "--out", str(tmp_path), "--workers", "2"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    c = json.loads((tmp_path / "robustness.json").read_text())
    assert c["command"] == f"ifpc robustness paper --out {tmp_path} --workers 2"
    assert c["executor"] == "2 local processes" and c["nominal"]["ifpc"]["fell"] is False
    assert [a["key"] for a in c["axes"]] == ["push+x@3", "push-x@3", "delay"]
    for a in c["axes"]:
        for k in ("ifpc", "hold"):
            r = a["results"][k]
            assert r["whole_range"] or (r["survived"] < r["fell"] and r["fell"] - r["survived"] <= a["tol"])
            assert r["probes"][-1]["x"] == a["hi"]                 # the bound was probed first
    delay = c["axes"][2]["results"]
    assert delay["hold"]["whole_range"] and len(delay["hold"]["probes"]) == 1
    assert not delay["ifpc"]["whole_range"] and 1 <= delay["ifpc"]["fell"] <= 24
    md = (tmp_path / "robustness.md").read_text()
    assert "| fault | IFPC | baseline (posture hold) |" in md and md.count("| push ") == 2
    assert "only +-x pushes exist" in md and "![push tolerance](push_tolerance.png)" in md
    assert (tmp_path / "push_tolerance.png").stat().st_size > 5000
    assert "planar scenario: pushes along +-x only" in out and "measurement delay" in out


def test_tiny_campaign_on_a_dask_local_cluster(tmp_path, capsys, monkeypatch):
    """--scheduler: the same tasks on a Dask LocalCluster (one in-process worker, 127.0.0.1, no dashboard)."""
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(robustness, "plan", lambda scenario, quick=False: Plan(
        moments=(), static_duration=1.0, delay_max=8, only=("delay",)))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
                                  protocol="tcp://", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        rc = main(["robustness", "paper", "--out", str(tmp_path), "--scheduler", address])
    out, err = capsys.readouterr()
    assert rc == 0, err
    c = json.loads((tmp_path / "robustness.json").read_text())
    assert c["executor"] == f"Dask scheduler {address}" and [a["key"] for a in c["axes"]] == ["delay"]
    assert c["axes"][0]["results"]["hold"]["whole_range"]
    assert "| measurement delay |" in (tmp_path / "robustness.md").read_text()
    assert not (tmp_path / "push_tolerance.png").exists()


@pytest.mark.parametrize("argv, what", [
    (("walk",), "ifpc: unknown scenario 'walk' (valid: paper, talos-one-foot)"),
    (("paper", "--workers", "0"), "ifpc: --workers must be >= 1, got 0"),
    (("paper", "--scheduler", "localhost"), "ifpc: --scheduler must be a scheduler address like tcp://host:port, "
                                            "got 'localhost'"),
    (("paper", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"), "ifpc: --scheduler not allowed with "
                                                                        "argument --workers"),
])
def test_bad_campaign_input_is_one_line(tmp_path, capsys, argv, what):
    rc = main(["robustness", *argv[:1], "--out", str(tmp_path / "o"), *argv[1:]])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith(what), err
    assert not (tmp_path / "o").exists()


def test_scheduler_without_dask_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)     # import fails as if not installed
    rc = main(["robustness", "paper", "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:8786"])
    err = capsys.readouterr().err
    assert rc == 2 and err.strip() == ("ifpc: --scheduler needs dask.distributed, which is not installed "
                                       "(pip install 'ifpc[dask]')")
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_quick_campaign(tmp_path, capsys):
    """The real `ifpc robustness paper --quick` (about half a minute on 2 cores): every planned axis
    bracketed for IFPC and for the posture-hold baseline, and the report written."""
    rc = main(["robustness", "paper", "--out", str(tmp_path), "--quick", "--workers", "2"])
    assert rc == 0, capsys.readouterr().err
    c = json.loads((tmp_path / "robustness.json").read_text())
    keys = [a["key"] for a in c["axes"]]
    assert keys[:2] == ["push+x@3", "push-x@3"] and "delay" in keys and len(keys) >= 6
    for a in c["axes"]:
        for k in ("ifpc", "hold"):
            r = a["results"][k]
            assert r["whole_range"] or r["survived"] < r["fell"], (a["key"], k, r)
    assert "| fault | IFPC | baseline (posture hold) |" in (tmp_path / "robustness.md").read_text()
