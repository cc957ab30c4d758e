#!/usr/bin/env bash
# grain's own regression gate (issue 11): runs the smoke study from an empty store and
# compares it with the committed one (results/smoke) under results/smoke/tolerance.yaml.
# Exits 1 on a regression; compare.html is written to build/smoke_gate/compare/ (a folder of its
# own: grain compare writes only into a new one or an earlier comparison's).
#   scripts/smoke_gate.sh            # after scripts/test.sh has built build/
#   BUILD_DIR=out scripts/smoke_gate.sh
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=${BUILD_DIR:-build}
grain="$build_dir/runner/grain"
out="$build_dir/smoke_gate"
rm -rf "$out"
# Two threads and two jobs, as results/smoke was made: the smoke study is bit-identical at a
# given thread count on one CPU; the tolerances allow for other CPUs.
"$grain" --threads 2 run configs/smoke.yaml --out "$out" --jobs 2 >/dev/null
# The committed study was timed on another day, perhaps on another machine: its timings are
# shown, not judged (scripts/perf_gate.sh is CI's speed check, both sides side by side).
"$grain" compare results/smoke/studies/smoke "$out/studies/smoke" \
  --tolerance results/smoke/tolerance.yaml --timings information --out "$out/compare"
