"""Fixtures of the motion generator's tests: the bundled scenarios on their committed folders."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def scenarios(compiled):
    """Every bundled scenario (ifpc.runtime.planning.SCENARIOS) by name, built once per session."""
    from ifpc.runtime.planning import SCENARIOS, scenario

    return {n: scenario(n, compiled(SCENARIOS[n][1])) for n in sorted(SCENARIOS)}
