#!/usr/bin/env bash
# Installs what is missing, configures, builds and runs every test.
#   scripts/test.sh            # Release build in build/
#   BUILD_DIR=out scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh

build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build_dir" -j "$jobs"
# Tests run two at a time; each keeps to one OpenMP thread unless it sets its own count,
# so that parallel tests do not oversubscribe the cores.
cd "$build_dir"
status=0
OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} ctest --output-on-failure -j "$jobs" --timeout 600 || status=$?
# The Slurm tests (label slurm) run against a single-node Slurm the slurm_up test starts;
# where it cannot start, they are skipped, and this says why.
if [ -f slurm/unavailable ]; then
  echo "test: the Slurm tests were skipped: Slurm cannot start here: $(cat slurm/unavailable)"
fi
if [ -f sge/unavailable ]; then
  echo "test: the Grid Engine tests were skipped: Grid Engine cannot start here: $(cat sge/unavailable)"
fi
# The bf16 kernel's tests skip only on a CPU without AMX-BF16 (on one with it they must pass).
if ! grep -qw amx_bf16 /proc/cpuinfo 2>/dev/null; then
  echo "test: the bf16 kernel tests were skipped: this CPU has no AMX-BF16 (bf16 runs in fp32 here)"
fi
exit $status
