#!/usr/bin/env bash
# The main job on the bundled default robot (the paper's HRP-2-like sagittal model):
# derive the C model terms, compile them, verify them against Pinocchio and MuJoCo, then run
# the paper's section-4 experiment in MuJoCo (out/paper/: log.csv, metrics.json, figures, report.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ifpc derive robots/hrp2_sagittal/robot.toml
.venv/bin/ifpc verify generated/hrp2_sagittal
.venv/bin/ifpc check-motion paper
.venv/bin/ifpc sim paper --out out/paper
echo "demo: the paper experiment's report is out/paper/report.md"
