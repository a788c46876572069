"""Paths of the bundled robots, for tests (importable because pyproject sets pythonpath = tests)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROBOTS = {
    "hrp2_sagittal": REPO / "robots" / "hrp2_sagittal" / "robot.toml",
    "talos_rf": REPO / "robots" / "talos" / "robot.toml",
}
