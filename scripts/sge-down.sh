#!/usr/bin/env bash
# Stops exactly what scripts/sge-up.sh started (the daemons named in $GRAIN_SGE_DIR/started,
# default build/sge), newest first, and nothing else: sge_execd and the jobs it was running,
# then sge_qmaster (which takes about 10 s to shut down). By signals, not qconf -ke/-km, which
# would reach whichever qmaster holds the port. The cell, its configuration and logs stay in
# the folder for reading; sge-up.sh makes a new cell at its next start.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=$(realpath -m "${GRAIN_SGE_DIR:-build/sge}")
[ -f "$dir/started" ] || exit 0

# Only the process started under that name for this cell (a pid can be reused).
ours() {
  [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ] &&
    tr '\0' '\n' 2>/dev/null <"/proc/$2/environ" | grep -qxF "SGE_ROOT=$dir/root"
}

# The processes under a pid (the shepherds and jobs under sge_execd), as "pid comm" lines.
descendants() {
  local child
  for child in $(ps -o pid= --ppid "$1" 2>/dev/null); do
    echo "$child $(cat "/proc/$child/comm" 2>/dev/null)"
    descendants "$child"
  done
}

tac "$dir/started" | while read -r name pid; do
  [ -n "${pid:-}" ] || continue
  ours "$name" "$pid" || continue
  jobs=$(descendants "$pid")
  kill "$pid" 2>/dev/null
  for _ in $(seq 200); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -9 "$pid" 2>/dev/null
  # The jobs outlive their sge_execd: their shepherds and processes, by what they were.
  echo "$jobs" | while read -r job comm; do
    [ -n "${job:-}" ] && [ "$(cat "/proc/$job/comm" 2>/dev/null)" = "$comm" ] && kill -9 "$job" 2>/dev/null
  done
done
rm -f "$dir/started"
