#!/usr/bin/env bash
# The main job on the bundled default robot (the paper's HRP-2-like sagittal model):
# derive the C model terms, compile them, verify them against Pinocchio and MuJoCo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ifpc derive robots/hrp2_sagittal/robot.toml
.venv/bin/ifpc verify generated/hrp2_sagittal
