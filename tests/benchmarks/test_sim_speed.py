"""benchmarks/sim_speed.py runs end to end (one short run per scenario): the closed loop's parts, the raw
MuJoCo stepping rate and the table with finite positive numbers; two mj_step calls per control period in
angle mode (the period's first steps without sensors, the last with them). No time is asserted."""

from __future__ import annotations

import math
import re
import sys

import pytest
from bundled import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

pytestmark = [pytest.mark.slow, pytest.mark.sim]


def test_sim_speed(tmp_path):
    import sim_speed

    rows = sim_speed.run(["paper"], duration=0.1, runs=1)
    (r,) = rows
    m = r["median_run"]
    assert m["ticks"] == 21 and not m["fell"]
    assert m["mj_step_calls_per_tick"] == 2.0  # the period: mj_step(nstep=9) without sensors, one step with them
    for x in (r["realtime_factor"], r["raw_realtime_factor"], r["cpu_realtime_factor"], r["raw_us_per_step"],
              r["in_loop_mujoco_realtime_factor"], *m["us_per_tick"].values()):
        assert math.isfinite(x) and x > 0, r
    table = sim_speed.markdown(rows, 0.1)
    (row,) = [ln for ln in table.splitlines() if ln.startswith("| paper (hrp2_sagittal) |")]
    assert len(re.findall(r"\d+\.\d+x", row)) >= 4 and "Targets (issue 12): paper at least 20x" in table

    doc = tmp_path / "benchmarks.md"
    doc.write_text(f"# B\n\nbefore\n\n{sim_speed.BEGIN}\nold\n{sim_speed.END}\n\nafter\n")
    sim_speed.write(table, doc)
    text = doc.read_text()
    assert "old" not in text and row in text and text.endswith("after\n") and text.count(sim_speed.BEGIN) == 1
