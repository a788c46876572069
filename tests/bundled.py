"""Paths of the bundled robots, for tests (importable because pyproject sets pythonpath = tests)."""

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {
    "alexander_rf": REPO / "robots" / "alexander" / "robot.toml",
    "hrp2_sagittal": REPO / "robots" / "hrp2_sagittal" / "robot.toml",
    "simple_humanoid_rf": REPO / "robots" / "simple_humanoid" / "robot.toml",
    "talos_rf": REPO / "robots" / "talos" / "robot.toml",
}
# The folders rooted at the second foot (`ifpc derive` of a config with second_foot writes them
# beside the first: generated/<name>_second/), by prefix -> the config they come from.
SECOND = {f"{name}_second": path for name, path in ROBOTS.items() if "second_foot" in tomllib.loads(path.read_text())}
# Every committed generated folder, by prefix -> its config.
FOLDERS = {**ROBOTS, **SECOND}
