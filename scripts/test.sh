#!/usr/bin/env bash
# Set up everything the test suite needs on a fresh machine (python3 and pip), then run it.
# Creates .venv, installs armtol with its test extras, installs Debian's chromium for the browser
# tests when it is missing (apt-get; as root or with sudo), then runs pytest. Extra arguments go
# to pytest, e.g. `bash scripts/test.sh -k kinematics`.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[test]'

if [ ! -x /usr/bin/chromium ]; then
  echo "installing Debian's chromium for the browser tests"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -q >/dev/null
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q chromium >/dev/null
fi

exec .venv/bin/python -m pytest "$@"
