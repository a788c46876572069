"""Helpers of the simulator tests: reading a run's log.csv back."""

from __future__ import annotations

import csv

import pytest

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
