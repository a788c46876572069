"""Shared fixtures: the bundled robots, their configs and compiled generated folders."""

from __future__ import annotations

import os
from pathlib import Path

# Headless offscreen rendering (tests/sim video): MuJoCo picks its GL backend when first imported,
# which may be before ifpc.sim sets this default.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest
from bundled import REPO, ROBOTS


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session", params=sorted(ROBOTS))
def robot(request) -> str:
    """Each bundled robot by its C prefix."""
    return request.param


@pytest.fixture(scope="session")
def compiled():
    """ifpc.runtime.load of a committed generated folder, by robot prefix (compiled once per session)."""
    from ifpc.runtime import load

    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load(REPO / "generated" / name)
        return cache[name]

    return get
