#!/usr/bin/env bash
# Set up what the tests and benchmarks need on a fresh machine (python3 and pip): .venv with armtol
# and its test extras (roboticstoolbox-python, statsmodels, playwright, ...), and Debian's chromium
# for the browser tests when it is missing (apt-get; as root or with sudo).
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
