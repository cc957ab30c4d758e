#!/usr/bin/env bash
# Fuzzes one of grain's file readers with libFuzzer (clang, address and undefined-behaviour
# sanitizers), starting from the committed seed corpus in fuzz/corpus/TARGET.
#   scripts/fuzz.sh TARGET SECONDS   # TARGET: npy, split, metadata, safetensors, study, or all
# New inputs that reach new code go to build-fuzz/corpus/TARGET (kept between runs); an
# input that crashes, hangs (-timeout 10 s) or allocates past 2 GB is written to
# build-fuzz/crashes/TARGET/ and the script exits 1. grain refuses any size past
# GRAIN_MEMORY_LIMIT_MB (1 GB here) with a named error, so such an allocation is a bug.
# Reproduce a crash with: build-fuzz/fuzz/TARGET_fuzzer build-fuzz/crashes/TARGET/crash-...
set -euo pipefail
cd "$(dirname "$0")/.."

targets=(npy split metadata safetensors study)
if [ $# -ne 2 ]; then
  echo "usage: scripts/fuzz.sh TARGET SECONDS   (TARGET: ${targets[*]} or all)" >&2
  exit 2
fi
if [ "$1" = all ]; then chosen=("${targets[@]}"); else chosen=("$1"); fi
for t in "${chosen[@]}"; do
  if [[ ! " ${targets[*]} " =~ " $t " ]]; then
    echo "scripts/fuzz.sh: unknown target '$t'; valid: ${targets[*]} or all" >&2
    exit 2
  fi
done
seconds=$2
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "scripts/fuzz.sh: SECONDS must be a whole number >= 1 (got '$seconds')" >&2
  exit 2
fi

scripts/setup.sh >/dev/null
build=build-fuzz
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGRAIN_FUZZ=ON \
    -DGRAIN_BUILD_TESTS=OFF -DGRAIN_BUILD_BENCH=OFF >/dev/null
fi
cmake --build "$build" -j2 --target "${chosen[@]/%/_fuzzer}" >"$build/build.log" 2>&1 || {
  echo "scripts/fuzz.sh: the build failed; see $build/build.log" >&2
  exit 1
}

status=0
for t in "${chosen[@]}"; do
  mkdir -p "$build/corpus/$t" "$build/crashes/$t"
  log="$build/crashes/$t/last.log"
  touch "$build/crashes/$t/.start"
  # -close_fd_mask=1: the study target's dry-run tables would fill the log.
  if GRAIN_MEMORY_LIMIT_MB=1024 LSAN_OPTIONS=suppressions=fuzz/lsan.supp "$build/fuzz/${t}_fuzzer" -max_total_time="$seconds" -timeout=10 \
      -rss_limit_mb=2048 -close_fd_mask=1 -print_final_stats=1 \
      -artifact_prefix="$build/crashes/$t/" "$build/corpus/$t" "fuzz/corpus/$t" >"$log" 2>&1; then
    # The last stats are the fuzzing process's: the split reader's child processes
    # (formats/dataset.cc, ProbeSplit) print their own when libhdf5 fails inside them, and
    # leave that input in crashes/ as well; those are named errors, counted apart.
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo '?')
    children=$(find "$build/crashes/$t" -name 'crash-*' -newer "$build/crashes/$t/.start" | wc -l)
    echo "fuzz $t: $runs inputs in $seconds s, no crash ($(ls "$build/corpus/$t" | wc -l) in the corpus)" \
      "$([ "$children" -gt 0 ] && echo "; $children inputs crashed libhdf5 in the child read, each a named error")"
  else
    echo "fuzz $t: FAILED; the input is in $build/crashes/$t/, the report in $log:" >&2
    grep -E 'ERROR|SUMMARY|terminate|what\(\)' "$log" | head -5 >&2
    status=1
  fi
done
exit $status
