"""benchmarks/speed_table.py runs end to end (few repetitions): the cross-check passes and the table
has its rows with finite positive numbers. No time is asserted."""

from __future__ import annotations

import re
import sys

import pytest
from bundled import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

pytestmark = pytest.mark.slow


def test_speed_table(tmp_path):
    import speed_table

    result = speed_table.run(["hrp2_sagittal"], reps=50, calls=3)
    assert result.checks["hrp2_sagittal"] <= 1e-9
    assert len(result.rows) == 5
    table = speed_table.markdown(result)
    rows = [ln for ln in table.splitlines() if ln.startswith("| hrp2_sagittal |")]
    assert len(rows) == 5
    for row in rows:
        numbers = [float(x) for x in re.findall(r"(\d+\.\d+)(?: us|x|k)", row)]
        assert numbers and all(0 < x < float("inf") for x in numbers), row
    assert "us" in rows[0] and "k / " in rows[0]
    assert "_terms_angle" in rows[1] and "IFPC_TORQUE=0" in rows[4] and "k / " in rows[4]

    doc = tmp_path / "benchmarks.md"
    doc.write_text(f"# B\n\nbefore\n\n{speed_table.BEGIN}\nold\n{speed_table.END}\n\nafter\n")
    speed_table.write(table, doc)
    text = doc.read_text()
    assert "old" not in text and rows[0] in text and text.endswith("after\n") and text.count(speed_table.BEGIN) == 1
