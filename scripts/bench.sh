#!/usr/bin/env bash
# Set up (scripts/setup-dev.sh), then run the benchmarks: kinematics against roboticstoolbox-python
# and a compiled reference loop, the workspace maps (in-process and on a Dask LocalCluster) and Sobol,
# tolerance allocation, start-up time and Monte Carlo memory, the viewer's latency and page load, and
# one tab flooding the viewer while 19 others work.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-dev.sh
.venv/bin/python -m bench.bench_kin
.venv/bin/python -m bench.bench_workspace
.venv/bin/python -m bench.bench_allocation
.venv/bin/python -m bench.bench_import
.venv/bin/python -m bench.bench_viewer
.venv/bin/python -m bench.bench_flood
