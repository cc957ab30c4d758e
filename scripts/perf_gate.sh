#!/usr/bin/env bash
# grain's side-by-side performance gate (issue 27): builds BASE in a worktree of its own,
# runs a subset of grain_bench on the base build and on this work tree's build interleaved
# (base, new, new, base, base, new, ...: each repetition a process of its own, so a drift of
# the machine hits both sides alike), and compares them with `grain compare`. Exits 1 when a
# benchmark is slower (p < 0.01 and its median up by more than 5 %, docs/reference.md) or
# reports an error in the new build only, 2 on bad input or a failure of the gate itself;
# compare.html is written to $OUT/compare/.
#   scripts/perf_gate.sh [BASE]          # BASE: a commit; default the merge base with main
#   PERF_REPS=10                         # repetitions per side
#   PERF_FILTER='^BM_...'                # the benchmarks (a regex; default below)
#   PERF_MIN_TIME=0.2                    # seconds per benchmark and repetition
#   BUILD_DIR=build OUT=build/perf_gate  # the new side's build; where the gate works
# The new side is $BUILD_DIR as built (scripts/test.sh builds it); the base is built in
# $OUT/base-src/build with ccache (CCACHE_BASEDIR makes both trees' paths relative, so the
# files they share come from the cache).
set -euo pipefail
# Any failure of the gate itself is exit 2: exit 1 means "slower" (or a benchmark that failed).
trap 'echo "perf_gate: failed at line $LINENO" >&2; exit 2' ERR
cd "$(dirname "$0")/.."
root=$(pwd)

base_ref=${1:-}
if [ -z "$base_ref" ]; then
  if ! base_ref=$(git merge-base HEAD main 2>/dev/null || git merge-base HEAD origin/main 2>/dev/null); then
    echo "perf_gate: no branch main or origin/main to take the merge base with: give BASE (a commit)" >&2
    exit 2
  fi
fi
if ! base=$(git rev-parse --verify --quiet "$base_ref^{commit}"); then
  echo "perf_gate: $base_ref: not a commit of this repository" >&2
  exit 2
fi
reps=${PERF_REPS:-10}
if ! [[ "$reps" =~ ^[1-9][0-9]*$ ]] || [ "$reps" -lt 5 ]; then
  echo "perf_gate: PERF_REPS=$reps: give a whole number of at least 5 (fewer cannot reach p < 0.01)" >&2
  exit 2
fi
# One benchmark per module, one thread each, each well under a second per repetition.
filter=${PERF_FILTER:-'^BM_(SinkhornDivergence/1360/1/|ExactW2/500/1/|MpmSubstep/700/|GnsForward/600/64/10/1/0/|GnsTrainStep/285/32/10/1/0/|RadiusGraph/1945/|CmaesIteration/12/20$)'}
min_time=${PERF_MIN_TIME:-0.2}
build_dir=$(realpath -m "${BUILD_DIR:-build}")
out=$(realpath -m "${OUT:-$build_dir/perf_gate}")
jobs=${JOBS:-2}
export CCACHE_BASEDIR=$root

# The base: a worktree at BASE (reused between runs), built where a build of the work tree
# would be, relative to its sources.
src=$out/base-src
mkdir -p "$out"
if [ -e "$src/.git" ] && git -C "$src" rev-parse --git-dir >/dev/null 2>&1; then
  git -C "$src" checkout --quiet --detach "$base"
else
  rm -rf "$src"
  git worktree prune
  git worktree add --quiet --detach "$src" "$base"
fi
start=$(date +%s)
# The base is built as the new side was.
build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build_dir/CMakeCache.txt" 2>/dev/null)
cmake -S "$src" -B "$src/build" -DCMAKE_BUILD_TYPE="${build_type:-Release}" >"$out/base-build.log" 2>&1 ||
  { tail -20 "$out/base-build.log" >&2; exit 2; }
cmake --build "$src/build" -j "$jobs" --target grain_bench >>"$out/base-build.log" 2>&1 ||
  { tail -20 "$out/base-build.log" >&2; exit 2; }
cmake --build "$build_dir" -j "$jobs" --target grain_bench grain >"$out/new-build.log" 2>&1 ||
  { tail -20 "$out/new-build.log" >&2; exit 2; }
built=$(date +%s)

declare -A bench=([base]="$src/build/bench/grain_bench" [new]="$build_dir/bench/grain_bench")
rm -rf "$out/base" "$out/new" "$out/compare"
mkdir -p "$out/base" "$out/new"
# Each side's list must match: a filter that matches nothing is refused by grain compare.
for ((i = 1; i <= reps; i++)); do
  if ((i % 2)); then order="base new"; else order="new base"; fi
  for side in $order; do
    "${bench[$side]}" --benchmark_filter="$filter" --benchmark_min_time="$min_time" \
      --benchmark_out="$out/$side/$(printf %03d "$i").json" --benchmark_out_format=json >/dev/null 2>>"$out/bench.log" ||
      { echo "perf_gate: the $side build's grain_bench failed (run $i; $out/bench.log)" >&2; exit 2; }
  done
done
measured=$(date +%s)
echo "perf_gate: base $(git rev-parse --short "$base") against the work tree ($(git rev-parse --short HEAD)$(
  git diff --quiet HEAD || echo ", with changes")), $reps repetitions a side; build $((built - start)) s," \
  "benchmarks $((measured - built)) s"
trap - ERR
rc=0
"$build_dir/runner/grain" compare "$out/base" "$out/new" --out "$out/compare" || rc=$?
exit $rc
