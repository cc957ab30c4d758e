#!/usr/bin/env bash
# Stops exactly what scripts/slurm-up.sh started (the daemons named in $GRAIN_SLURM_DIR/started,
# default build/slurm), newest first, and nothing else: a munged that was already running
# stays. The configuration and logs stay in the folder for reading.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=$(realpath -m "${GRAIN_SLURM_DIR:-build/slurm}")
[ -f "$dir/started" ] || exit 0
tac "$dir/started" | while read -r name pid; do
  [ -n "${pid:-}" ] || continue
  # Only the process started under that name (a pid can be reused).
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$name" ] || continue
  kill "$pid" 2>/dev/null
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -9 "$pid" 2>/dev/null
done
rm -f "$dir/started"
