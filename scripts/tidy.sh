#!/usr/bin/env bash
# Runs .clang-tidy's checks (Debian's clang-tidy 14) over grain's library and CLI sources,
# with the compile commands of a configured build (scripts/test.sh makes build/).
#   scripts/tidy.sh [FILE...]      # default: every .cc outside tests/, bench/, third_party/
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
if [ ! -f "$build_dir/compile_commands.json" ]; then
  echo "tidy: $build_dir/compile_commands.json is missing; configure first (scripts/test.sh)" >&2
  exit 2
fi
if [ $# -gt 0 ]; then files=("$@"); else mapfile -t files < <(git ls-files '*.cc' | grep -Ev '^(tests|bench|third_party)/'); fi
jobs=${JOBS:-$(nproc)}
printf '%s\n' "${files[@]}" | xargs -P "$jobs" -n 4 clang-tidy -p "$build_dir" --quiet
echo "tidy: ${#files[@]} files clean"
