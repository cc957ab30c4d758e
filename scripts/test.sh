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
# The bf16 kernel's tests skip only on a CPU without AVX512-BF16; on one with it they must
# pass, on AMX's kernel where the CPU has AMX-BF16, else on AVX512-BF16's.
if grep -qw amx_bf16 /proc/cpuinfo 2>/dev/null && grep -qw avx512_bf16 /proc/cpuinfo 2>/dev/null; then
  echo "test: the bf16 tests ran the amx kernel (and the avx512_bf16 kernel beside it)"
elif grep -qw avx512_bf16 /proc/cpuinfo 2>/dev/null; then
  echo "test: the bf16 tests ran the avx512_bf16 kernel (this CPU has no AMX-BF16, so the test comparing" \
    "the two kernels was skipped)"
else
  echo "test: the bf16 kernel tests were skipped: this CPU has no AVX512-BF16 (bf16 runs in fp32 here)"
fi
exit $status
