#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite. pytest's own exit code is the result:
# 0 all passed, 1 failures, 5 no test collected (a failure too).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# A config with second_foot has two folders, generated/<name>/ and generated/<name>_second/ (rooted
# at the second foot): --check compares both.
.venv/bin/ifpc derive robots/hrp2_sagittal/robot.toml --check
.venv/bin/ifpc derive robots/talos/robot.toml --check
.venv/bin/ifpc derive robots/simple_humanoid/robot.toml --check
.venv/bin/ifpc derive robots/alexander/robot.toml --check
# -P: the checkout's ifpc/ folder must not shadow the installed package (python -m would put the
# current folder first on sys.path).
exec .venv/bin/python -P -m pytest "$@"
