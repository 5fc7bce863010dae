#!/usr/bin/env bash
# Set up everything the test suite needs on a fresh machine (scripts/setup-dev.sh), then run it.
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -k kinematics`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-dev.sh
exec .venv/bin/python -m pytest "$@"
