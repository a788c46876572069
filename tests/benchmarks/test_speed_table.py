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
    assert len(result.rows) == 6
    table = speed_table.markdown(result)
    rows = [ln for ln in table.splitlines() if ln.startswith("| hrp2_sagittal |")]
    assert len(rows) == 6
    for row in rows:
        numbers = [float(x) for x in re.findall(r"(\d+\.\d+)(?: us|x|k)", row)]
        assert numbers and all(0 < x < float("inf") for x in numbers), row
    assert "us" in rows[0] and "k / " in rows[0]
    assert "_terms_angle" in rows[1] and "IFPC_TORQUE=0" in rows[4] and "k / " in rows[4]
    assert "control law alone" in rows[5]
    assert "Targets" not in table  # only for talos_rf
    doc = tmp_path / "benchmarks.md"
    doc.write_text(f"# B\n\nbefore\n\n{speed_table.BEGIN}\nold\n{speed_table.END}\n\nafter\n")
    speed_table.write(table, doc)
    text = doc.read_text()
    assert "old" not in text and rows[0] in text and text.endswith("after\n") and text.count(speed_table.BEGIN) == 1


def test_targets_say_met_or_not():
    """Each target's verdict follows its threshold (synthetic rows: no timing involved)."""
    import speed_table
    from speed_table import Result, Row

    def verdicts(terms_ratio, tick_us, law_us):
        rows = [Row("talos_rf", "terms", "", 10.0 * terms_ratio, 10.0),
                Row("talos_rf", "tick_angle", "", 16.0, tick_us),
                Row("talos_rf", "law", "", None, law_us)]
        lines = speed_table.targets(Result(rows=rows))
        assert len(lines) == len(speed_table.TARGETS)
        return ["**met**" in ln for ln in lines]

    assert verdicts(12.0, 4.0, 1.5) == [True, True, True, True]
    assert verdicts(11.9, 5.01, 1.51) == [False, False, False, False]
    assert verdicts(12.5, 4.5, 2.0) == [True, True, False, False]  # 16 / 4.5 = 3.6x < 4x
