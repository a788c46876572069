"""benchmarks/fetch_rate.py runs end to end (the smallest synthetic size, few repetitions): the synthetic
function and the terms compile, run and have a positive size and time. No rate is asserted."""

from __future__ import annotations

import sys

import pytest
from bundled import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

pytestmark = pytest.mark.slow


def test_fetch_rate_runs(monkeypatch):
    import fetch_rate
    from ifpc import bundled

    monkeypatch.setattr(fetch_rate, "SIZES", (200,))
    rows, terms = fetch_rate.measure(bundled.generated_folder("hrp2_sagittal").resolve(), reps=5, runs=1)
    assert [r[0] for r in rows] == ["synthetic, 200 statements"]
    for label, size, t in [*rows, terms]:
        assert size > 200 * 8 if label.startswith("synthetic") else size > 1000, (label, size)
        assert 0 < t < 1.0, (label, t)
    assert terms[0] == "`hrp2_sagittal_terms`"
    table = fetch_rate.markdown(rows, terms)
    assert table.count("\n") == 3 and "| `hrp2_sagittal_terms` |" in table
