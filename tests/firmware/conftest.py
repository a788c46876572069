"""Fixtures of the firmware tests: float folders of the bundled robots, derived once per session."""

from __future__ import annotations

from pathlib import Path

import pytest
from bundled import ROBOTS


@pytest.fixture(scope="session")
def float_folder(tmp_path_factory):
    """`ifpc derive CONFIG --real float` of a bundled robot into a session temp folder, by prefix."""
    from ifpc.derive.codegen import write_folder
    from ifpc.derive.pipeline import derive

    base = tmp_path_factory.mktemp("float")
    cache: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in cache:
            dest = base / name
            files = derive(ROBOTS[name], out=dest, real="float").files
            write_folder(files, dest)
            cache[name] = dest
        return cache[name]

    return get
