#!/usr/bin/env bash
# Checks that grain's C++ sources follow .clang-format (Debian's clang-format 14), or with
# --fix rewrites them. CI runs the check and fails on unformatted code.
#   scripts/format.sh          # list the files that differ; exit 1 if any
#   scripts/format.sh --fix    # format them in place
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h' | grep -v '^third_party/')
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  if ! clang-format --dry-run --Werror "$f" >/dev/null 2>&1; then bad+=("$f"); fi
done
if [ ${#bad[@]} -gt 0 ]; then
  printf 'format: not formatted (scripts/format.sh --fix): %s\n' "${bad[@]}" >&2
  exit 1
fi
echo "format: ${#files[@]} files formatted"
