"""benchmarks/scaling.py: the synthetic humanoid-like trees have the joints asked for, and one small
robot goes through derive, Pinocchio's cross-check and the measurements. No time is asserted."""

from __future__ import annotations

import math
import sys

import pytest
from bundled import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

import scaling  # noqa: E402


@pytest.mark.parametrize("nj", range(6, 62))
def test_chain_lengths(nj):
    n = scaling.chain_lengths(nj)
    assert sum(n.values()) == nj and n["r_leg"] == 6
    text, tips, names = scaling.urdf(nj)
    assert len(names) == nj == text.count('type="revolute"') and "r_leg" in tips


def test_out_of_range():
    with pytest.raises(ValueError):
        scaling.chain_lengths(62)


@pytest.mark.slow
def test_measure_small_robot(tmp_path):
    p = scaling.measure(10, tmp_path, reps=20, calls=2)
    assert p.nj == 10 and p.ops > 0 and p.rel <= 1e-9
    for x in (p.c_kb, p.derive_s, p.derive_cpu, p.compile_s, p.ifpc_us, p.pin_us, p.ifpc_ir, p.pin_ir):
        assert math.isfinite(x) and x > 0
    assert "| 10 |" in scaling.markdown([p], 20)
