#!/usr/bin/env bash
# Set up (scripts/setup-dev.sh), then run the benchmarks: kinematics against roboticstoolbox-python
# and a compiled reference loop, the workspace maps (in-process and on a Dask LocalCluster) and Sobol,
# then the viewer's latency and page load.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-dev.sh
.venv/bin/python -m bench.bench_kin
.venv/bin/python -m bench.bench_workspace
.venv/bin/python -m bench.bench_viewer
