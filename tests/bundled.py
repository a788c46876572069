"""Paths of the bundled robots, for tests (importable because pyproject sets pythonpath = tests)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {
    "alexander_rf": REPO / "robots" / "alexander" / "robot.toml",
    "hrp2_sagittal": REPO / "robots" / "hrp2_sagittal" / "robot.toml",
    "simple_humanoid_rf": REPO / "robots" / "simple_humanoid" / "robot.toml",
    "talos_rf": REPO / "robots" / "talos" / "robot.toml",
}
