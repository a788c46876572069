"""Fixtures of the motion generator's tests: the bundled scenarios on their committed folders."""

from __future__ import annotations

import pytest

from ifpc import registry


@pytest.fixture(scope="session")
def scenarios(compiled):
    """Every bundled scenario (ifpc.registry.robots()) by name, built once per session."""
    from ifpc.runtime.planning import scenario

    return {n: scenario(n, compiled(registry.robots()[n])) for n in sorted(registry.robots())}
