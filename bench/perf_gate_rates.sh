#!/usr/bin/env bash
# The performance gate's noise floor and detection rates (issue 27; bench/README.md): runs
# scripts/perf_gate.sh RUNS times with the base at HEAD and, as the new side, either the
# work tree's own build (SLOWDOWN 0: the same code on both sides, so any "slower" is a
# false alarm) or a build of HEAD whose Sinkhorn divergence (metrics/sinkhorn.cc, the
# uniform-weights overload BM_SinkhornDivergence times) busy-waits SLOWDOWN times its own
# time after each call: a patch made in a worktree of its own for this measurement, never
# committed. Prints, per run, the gate's exit and each benchmark's change and verdict, then
# the counts.
#   bench/perf_gate_rates.sh RUNS [SLOWDOWN]      # e.g. 20 0, 20 0.1, 20 0.3
#   OUT=build/perf_gate_rates                     # logs, pages, the slowed worktrees
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?give the number of gate runs}
slowdown=${2:-0}
out=$(realpath -m "${OUT:-build/perf_gate_rates}")
mkdir -p "$out"
head=$(git rev-parse --short HEAD)
if [ "$slowdown" = 0 ]; then
  if ! git diff --quiet HEAD; then
    echo "perf_gate_rates: the work tree differs from HEAD; the same-code measurement needs it clean" >&2
    exit 2
  fi
  build_dir=$(realpath -m "${BUILD_DIR:-build}")
else
  tree=$out/slow-$slowdown
  if [ ! -e "$tree/.git" ]; then
    git worktree prune
    git worktree add --quiet --detach "$tree" HEAD
  fi
  git -C "$tree" checkout --quiet -- .  # an earlier run's patch undone
  git -C "$tree" checkout --quiet --detach "$(git rev-parse HEAD)"
  /usr/bin/python3 - "$tree/metrics/sinkhorn.cc" "$slowdown" <<'EOF'
import sys
path, factor = sys.argv[1], float(sys.argv[2])
s = open(path).read()
old = """  return SinkhornDivergence(x, a, y, b, options, gradient);
}"""
assert s.count(old) == 1, "metrics/sinkhorn.cc changed: update bench/perf_gate_rates.sh's patch"
new = """  const auto slowdown_start = std::chrono::steady_clock::now();
  SinkhornResult slowed = SinkhornDivergence(x, a, y, b, options, gradient);
  const auto slowdown_end = std::chrono::steady_clock::now();
  const auto slowdown_until = slowdown_end + (slowdown_end - slowdown_start) * %r;
  while (std::chrono::steady_clock::now() < slowdown_until) {
  }
  return slowed;
}""" % factor
s = s.replace(old, new).replace("#include <cmath>", "#include <chrono>\n#include <cmath>", 1)
open(path, "w").write(s)
EOF
  build_dir=$tree/build
  CCACHE_BASEDIR=$(pwd) cmake -S "$tree" -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >"$out/slow-$slowdown.build.log"
  CCACHE_BASEDIR=$(pwd) cmake --build "$build_dir" -j "${JOBS:-2}" --target grain_bench grain \
    >>"$out/slow-$slowdown.build.log"
fi
label=$slowdown
slower=0
detected=0
: >"$out/rates-$label.txt"
for ((i = 1; i <= runs; i++)); do
  set +e
  OUT=$(realpath -m build/perf_gate) BUILD_DIR=$build_dir scripts/perf_gate.sh HEAD >"$out/run-$label-$i.log" 2>&1
  rc=$?
  set -e
  if [ "$rc" -gt 1 ]; then
    cat "$out/run-$label-$i.log" >&2
    exit "$rc"
  fi
  cp build/perf_gate/compare/compare.html "$out/compare-$label-$i.html"
  /usr/bin/python3 - "$out/compare-$label-$i.html" "$i" "$rc" <<'EOF' | tee -a "$out/rates-$label.txt"
import re, sys
html, run, rc = open(sys.argv[1]).read(), sys.argv[2], sys.argv[3]
cells = []
for name, change, p, verdict in re.findall(
        r'<tr class="[^"]*"><td>([^<]*)</td><td>[^<]*</td><td>[^<]*</td><td>[^<]*</td><td>([^<]*)</td>'
        r'<td>([^<]*)</td><td>([^<]*)', html):
    short = name.split("/")[0].replace("BM_", "")
    cells.append("%s %s p=%s %s" % (short, change.split(" [")[0].replace(" ", ""), p, verdict))
print("run %s exit %s | %s" % (run, rc, " | ".join(cells)))
EOF
  grep -q "SinkhornDivergence[^|]* slower" <(tail -1 "$out/rates-$label.txt") && detected=$((detected + 1))
  if [ "$rc" = 1 ]; then slower=$((slower + 1)); fi
done
others=$(grep -o "| [A-Za-z0-9]* [^|]* slower" "$out/rates-$label.txt" | grep -vc "SinkhornDivergence" || true)
echo "perf_gate_rates: HEAD $head, slowdown $slowdown of the Sinkhorn divergence, $runs gate runs:" \
  "$slower exited 1 (slower); BM_SinkhornDivergence judged slower in $detected;" \
  "other benchmarks judged slower $others times" | tee -a "$out/rates-$label.txt"
