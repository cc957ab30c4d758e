#!/usr/bin/env bash
# Fault drills too long for the test suite (issue 12), run on the smoke study with the
# build in build/ (scripts/test.sh builds it). Each prints what it did and exits 1 on the
# first broken promise.
#   scripts/drills.sh kill [N]     # kill -9 of `grain run` at N (10) random moments, rerun
#                                  # each time: metrics identical to an uninterrupted run,
#                                  # no temporary left behind or taken as complete
#   scripts/drills.sh concurrent   # two `grain run` on one --out at once: each job done once
#   scripts/drills.sh diskfull     # a 6 MB tmpfs as --out (DISK_MB) (needs root): a clear error, exit
#                                  # non-zero, nothing half-written complete, then the rerun
#                                  # on a roomy disk completes and matches
#   scripts/drills.sh filesize     # a file-size limit (ulimit -f FILE_KB, 256; SIGXFSZ ignored, so
#                                  # writes past it fail): no crash, a clear error, nothing
#                                  # incomplete stored, the rerun without it completes and matches
#   scripts/drills.sh all
# Work goes to ${DRILL_DIR:-build/drills}.
set -euo pipefail
cd "$(dirname "$0")/.."

dir=${DRILL_DIR:-build/drills}
# The drill runs a copy of the build (and its renderer module): rebuilding while a drill
# runs does not mix two builds in one drill.
mkdir -p "$dir/bin"
cp "${GRAIN:-build/runner/grain}" "$dir/bin/grain"
cp "$(dirname "${GRAIN:-build/runner/grain}")/../reports/libgrain_render.so" "$dir/bin/"
export GRAIN_RENDER_PLUGIN="$PWD/$dir/bin/libgrain_render.so"
grain="$dir/bin/grain"
study=configs/smoke.yaml
run_args=(--threads 2 run "$study" --jobs 2)
mkdir -p "$dir"
printf 'default: 0\n' >"$dir/identical.yaml"

fail() { echo "drill: FAILED: $*" >&2; exit 1; }

# The uninterrupted run every drill compares with (its seconds are the kill window).
reference() {
  if [ ! -f "$dir/ref/studies/smoke/run.json" ]; then
    rm -rf "$dir/ref"
    local start=$(date +%s.%N)
    "$grain" "${run_args[@]}" --out "$dir/ref" >/dev/null 2>"$dir/ref.err" || fail "the reference run failed"
    awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f\n", b - a }' >"$dir/ref.seconds"
  fi
}

# Metric values identical to the reference (grain compare at tolerance 0, both ways). The
# timings are information: a drill's rerun shares the machine with whatever else runs.
identical() {
  local out=$1
  local line
  line=$("$grain" compare "$dir/ref/studies/smoke" "$out/studies/smoke" --tolerance "$dir/identical.yaml" \
    --timings information --out "$out/compare" 2>&1 | tail -1)
  [[ "$line" == *" 0 changed"* ]] || fail "$out differs from the uninterrupted run: $line"
  echo "$line"
}

# Nothing temporary left in the store or the study folder, and every folder of the store
# that looks complete has its summary.
clean() {
  local out=$1
  local left
  left=$(find "$out/store" "$out/studies" \( -name '.tmp-*' -o -name '*.tmp.*' -o -name '*.old-*' \) | head -5)
  [ -z "$left" ] || fail "temporaries left behind in $out: $left"
  # A job set aside as damaged was stored incomplete or changed by the fault.
  left=$(find "$out/store" -name '.damaged-*' | head -5)
  [ -z "$left" ] || fail "a stored job was damaged in $out: $left"
  for folder in "$out"/store/*/*/; do
    [ -f "$folder/summary.json" ] || fail "$folder is in the store without its summary"
  done
}

drill_kill() {
  local n=${1:-10}
  reference
  local window
  window=$(cat "$dir/ref.seconds")
  echo "kill drill: $n moments within the uninterrupted run's ${window} s"
  RANDOM=12  # the moments are the same every time the drill runs
  for i in $(seq 1 "$n"); do
    local out="$dir/kill$i"
    rm -rf "$out"
    local moment
    moment=$(awk -v w="$window" -v r="$RANDOM" 'BEGIN { printf "%.2f", w * r / 32767 }')
    setsid "$grain" "${run_args[@]}" --out "$out" >/dev/null 2>&1 &
    local pid=$!
    sleep "$moment"
    local stage
    stage=$(ls -t "$out/store" 2>/dev/null | head -1)
    kill -9 -- "-$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
    "$grain" "${run_args[@]}" --out "$out" >/dev/null 2>"$out.err" || fail "the rerun after the kill at $moment s failed"
    clean "$out"
    echo "  kill at ${moment} s (during ${stage:-start-up}), rerun: $(identical "$out")"
  done
}

drill_concurrent() {
  reference
  local out="$dir/concurrent"
  rm -rf "$out"
  "$grain" "${run_args[@]}" --out "$out" >/dev/null 2>"$out.a.err" &
  local a=$!
  "$grain" "${run_args[@]}" --out "$out" >/dev/null 2>"$out.b.err" &
  local b=$!
  wait "$a" || fail "the first of the two runs failed"
  wait "$b" || fail "the second of the two runs failed"
  for stage in simulate dataset baseline train evaluate plan execute render; do
    local jobs ok_a ok_b
    jobs=$(grep -oP "^$stage: \K[0-9]+(?= jobs)" "$out.a.err")
    ok_a=$(grep -oP "^$stage: .* \K[0-9]+(?= ok)" "$out.a.err")
    ok_b=$(grep -oP "^$stage: .* \K[0-9]+(?= ok)" "$out.b.err")
    [ $((ok_a + ok_b)) -eq "$jobs" ] || fail "$stage: $jobs jobs, but the runs did $ok_a and $ok_b"
    echo "  $stage: $jobs jobs, $ok_a by one run and $ok_b by the other"
  done
  clean "$out"
  echo "concurrent drill: $(identical "$out")"
}

drill_diskfull() {
  [ "$(id -u)" -eq 0 ] || { echo "diskfull drill: skipped (mounting a tmpfs needs root)"; return 0; }
  reference
  local mount="$dir/full"
  mkdir -p "$mount"
  mountpoint -q "$mount" && umount "$mount"
  mount -t tmpfs -o size=${DISK_MB:-6}m tmpfs "$mount"
  trap 'umount "$dir/full" 2>/dev/null || true' RETURN
  local status=0
  "$grain" "${run_args[@]}" --out "$mount" >/dev/null 2>"$dir/full.err" || status=$?
  [ "$status" -ne 0 ] || fail "a run on a full disk exited 0"
  grep -q "No space left on device" "$dir/full.err" || fail "no clear error on the full disk: $(tail -3 "$dir/full.err")"
  echo "diskfull drill: exit $status, $(grep -c 'No space left on device' "$dir/full.err") messages naming the full disk, e.g."
  grep -m1 "No space left on device" "$dir/full.err" | cut -c1-200 | sed 's/^/  /'
  # Whatever the full disk holds as complete must be whole: every summary parses and every
  # file it lists is there (the rerun reads them).
  for folder in "$mount"/store/*/*/; do
    [ -f "$folder/summary.json" ] || fail "$folder is in the store without its summary"
    /usr/bin/python3 -c "import json,sys; json.load(open(sys.argv[1]))" "$folder/summary.json" ||
      fail "$folder/summary.json is not whole"
  done
  local complete
  complete=$(ls -d "$mount"/store/*/*/ 2>/dev/null | wc -l)
  local roomy="$dir/roomy"
  rm -rf "$roomy"
  cp -a "$mount" "$roomy"
  "$grain" "${run_args[@]}" --out "$roomy" >/dev/null 2>"$roomy.err" || fail "the rerun on a roomy disk failed"
  clean "$roomy"
  echo "  $complete jobs were complete on the full disk; the rerun on a roomy disk: $(identical "$roomy")"
}

drill_filesize() {
  reference
  local out="$dir/filesize"
  rm -rf "$out"
  local status=0
  # Ignored, SIGXFSZ stays ignored in grain (an ignored signal is inherited across exec), so a
  # write past the limit fails with EFBIG instead of stopping the process.
  (ulimit -f "${FILE_KB:-256}"; trap '' XFSZ; exec "$grain" "${run_args[@]}" --out "$out") >/dev/null \
    2>"$out.err" || status=$?
  [ "$status" -ne 0 ] || fail "a run past a file-size limit exited 0"
  [ "$status" -lt 128 ] || fail "a run past a file-size limit died of a signal (exit $status)"
  grep -q "File too large" "$out.err" || fail "no clear error past the file-size limit: $(tail -3 "$out.err")"
  echo "filesize drill: exit $status, $(grep -c 'File too large' "$out.err") messages naming the limit, e.g."
  grep -m1 "File too large" "$out.err" | cut -c1-200 | sed 's/^/  /'
  local complete
  complete=$(find "$out/store" -mindepth 2 -maxdepth 2 -type d ! -name '.*' 2>/dev/null | wc -l)
  "$grain" "${run_args[@]}" --out "$out" >/dev/null 2>"$out.rerun.err" || fail "the rerun without the limit failed"
  ! grep -q "damaged in the store" "$out.rerun.err" || fail "the limit left a damaged job: $(grep -m1 damaged "$out.rerun.err")"
  clean "$out"
  echo "  $complete jobs were complete under the limit, none damaged; the rerun without it: $(identical "$out")"
}

case "${1:-}" in
  kill) drill_kill "${2:-10}" ;;
  concurrent) drill_concurrent ;;
  diskfull) drill_diskfull ;;
  filesize) drill_filesize ;;
  all) drill_kill 10; drill_concurrent; drill_diskfull; drill_filesize ;;
  *) echo "usage: scripts/drills.sh kill [N] | concurrent | diskfull | filesize | all" >&2; exit 2 ;;
esac
