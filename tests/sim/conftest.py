"""Helpers of the simulator tests: reading a run's log.csv back."""

from __future__ import annotations

import csv

import pytest

from ifpc.derive.config import erd_share_dir
from ifpc.sim.harness import Log


def _value(text: str):
    try:
        return float(text)
    except ValueError:
        return text  # status, phase


def read_log_csv(path) -> Log:
    """A :class:`ifpc.sim.harness.Log` of a log.csv (`Log.write_csv`): numbers as floats, other cells as strings."""
    with open(path, newline="") as f:
        header, *rows = csv.reader(f)
    log = Log()
    log.columns = {name: [_value(r[i]) for r in rows] for i, name in enumerate(header)}
    log.n = len(rows)
    return log


@pytest.fixture(scope="session")
def read_log():
    return read_log_csv


#: a humanoid config no scenario tunes: the required keys and second_foot only (no [sole]: from the foot's
#: collision geometry; no [posture]: solved)
MINIMAL = """\
name = "talos_min"
model = "{model}"
support_frame = "right_sole_link"
base_frame = "base_link"
planar = false
locked = {{ gripper_left_joint = 0.0, gripper_right_joint = 0.0 }}
second_foot = "left_foot"

[[extremity]]
name = "left_foot"
frame = "left_sole_link"

[[extremity]]
name = "right_hand"
frame = "gripper_right_base_link"

[[extremity]]
name = "left_hand"
frame = "gripper_left_base_link"
"""


@pytest.fixture(scope="session")
def minimal_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("robot") / "robot.toml"
    path.write_text(MINIMAL.format(model=erd_share_dir() / "talos_data/robots/talos_reduced.urdf"))
    return path
