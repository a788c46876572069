"""benchmarks/law_bounds.py runs end to end (few ticks, one round): every edit applies to today's runtime,
every edited tick runs without an error or a damped tick, and the table is written between its markers.
No time is asserted."""

from __future__ import annotations

import re
import sys

import pytest
from bundled import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

pytestmark = pytest.mark.slow


def test_law_bounds_run_and_write(tmp_path):
    import law_bounds
    from ifpc import bundled

    folder = bundled.generated_folder("hrp2_sagittal").resolve()
    base, bounds = law_bounds.run(folder, rounds=1, ticks=300)
    assert 0 < base < float("inf")
    assert [b.name for b, _ in bounds] == [b.name for b in law_bounds.BOUNDS]
    assert all(0 < t < float("inf") for _, t in bounds)
    table = law_bounds.markdown(folder.name, base, bounds, 1, 300)
    rows = [ln for ln in table.splitlines() if ln.startswith("| ") and " us |" in ln]
    assert len(rows) == len(law_bounds.BOUNDS)
    for row in rows:
        assert len(re.findall(r"-?\d+\.\d+ us", row)) == 2, row
    doc = tmp_path / "benchmarks.md"
    doc.write_text(f"# B\n\n{law_bounds.BEGIN}\nold\n{law_bounds.END}\n\nafter\n")
    law_bounds.write(table, doc)
    text = doc.read_text()
    assert "old" not in text and rows[0] in text and text.endswith("after\n")


def test_an_edit_that_no_longer_applies_stops(tmp_path):
    import law_bounds

    stale = (law_bounds.Edit("ifpc.c", "this text is not in the runtime", ""),)
    with pytest.raises(SystemExit, match="no longer applies"):
        law_bounds.edited_runtime(stale, tmp_path)
