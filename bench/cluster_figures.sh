#!/usr/bin/env bash
# The batch executor's figures on a single-node scheduler on this machine, as root: Slurm
# (scripts/slurm-up.sh; issue 13) or, with SCHEDULER=gridengine, Grid Engine
# (scripts/sge-up.sh; issue 24):
#   1. submission overhead: seconds from `grain run --executor NAME` to every job queued,
#      for the smoke study and configs/small.yaml's graph, with the jobs held (--hold), so
#      that nothing runs; RUNS runs each (default 5), median;
#   2. the smoke study on the scheduler (1 thread per task, 2 tasks at once on the 2 cores) against
#      the local executor (--jobs 2 --threads 2: 1 thread a job when two run, both threads
#      for a stage's lone job): wall time, the stages' spans from the jobs' logs, and
#      grain compare of every metric;
#   3. a train job requeued half-way (as preemption does) and resumed: the steps
#      lost, and its model against the same model trained without interruption, tensor by tensor.
# Prints one line per figure; the raw outputs stay in $WORK (default build/NAME-figures).
#   [SCHEDULER=gridengine] bench/cluster_figures.sh [build/runner/grain]
set -euo pipefail
cd "$(dirname "$0")/.."
grain=$(realpath "${1:-build/runner/grain}")
runs=${RUNS:-5}
scheduler=${SCHEDULER:-slurm}
work=$(realpath -m "${WORK:-build/$scheduler-figures}")
rm -rf "$work" && mkdir -p "$work"
# Per scheduler: start it; hold submitted jobs; count this user's queued tasks; its version.
if [ "$scheduler" = slurm ]; then
  eval "$(scripts/slurm-up.sh)"
  hold=--sbatch-arg=--hold
  queued() { squeue --me -h -r -o %i | wc -l; }
  version="slurm $(sinfo -V)"
else
  eval "$(scripts/sge-up.sh)"
  hold=--qsub-arg=-h
  queued() { qstat -u '*' -g d | tail -n +3 | wc -l; }
  version="$(qstat -help | head -1)"
fi
now() { date +%s.%N; }
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
echo "grain $("$grain" --version | head -1); $(nproc) cores; $version"

# 1. Submission overhead, jobs held.
for study in smoke small; do
  for run in $(seq "$runs"); do
    out="$work/submit-$study-$run"
    start=$(now)
    "$grain" run "configs/$study.yaml" --out "$out" --executor "$scheduler" "$hold" >"$out.txt" 2>&1
    end=$(now)
    tasks=$(queued)
    echo "$start $end $tasks" | awk '{ printf "%.3f %d\n", $2 - $1, $3 }' >>"$work/submit-$study.times"
    "$grain" cancel "$out/studies/$study" >/dev/null
    while [ "$(queued)" -gt 0 ]; do sleep 0.2; done
  done
  line=$(grep "^submitted" "$work/submit-$study-1.txt")
  echo "submission $study: median $(cut -d' ' -f1 "$work/submit-$study.times" | median) s over $runs runs" \
    "(runs: $(cut -d' ' -f1 "$work/submit-$study.times" | tr '\n' ' ')); $(cut -d' ' -f2 "$work/submit-$study.times" | head -1) tasks in the queue; $line"
done

# 2. The smoke study, local against the scheduler.
start=$(now)
"$grain" --threads 2 run configs/smoke.yaml --jobs 2 --out "$work/local" >"$work/local.txt" 2>&1
local_seconds=$(echo "$start $(now)" | awk '{ printf "%.1f", $2 - $1 }')
start=$(now)
"$grain" run configs/smoke.yaml --out "$work/cluster" --executor "$scheduler" --threads-per-job 1 --wait \
  --set executor.poll_seconds=1 >"$work/cluster.txt" 2>&1
cluster_seconds=$(echo "$start $(now)" | awk '{ printf "%.1f", $2 - $1 }')
compared=$("$grain" compare "$work/local/studies/smoke" "$work/cluster/studies/smoke" --out "$work/compare" | head -1)
echo "smoke: local (--jobs 2 --threads 2: 1 thread a job when two run, both for a lone job) $local_seconds s; $scheduler (1 core per task) $cluster_seconds s (submit to report, --wait polling every 1 s); compare: $compared"

# Where the scheduler run's time went: each stage from its first job's start to its last's end.
for stage in simulate dataset baseline train evaluate plan execute render; do
  grep -h -e " start " -e " end status " "$work"/cluster/store/$stage/*/job.log |
    awk -v s=$stage '{ split($1, t, /[T:Z]/); x = t[2] * 3600 + t[3] * 60 + t[4]; if (!m || x < m) m = x; if (x > M) M = x }
      END { printf "%s %d-%d ", s, m % 3600, M % 3600 }'
done >"$work/cluster-spans.txt"
echo "smoke on $scheduler, stage spans (seconds within the hour): $(cat "$work/cluster-spans.txt")"
# 3. A train job requeued half-way and resumed. The smoke base trained 3,000 steps, its
# state saved every 100 steps, progress logged every 10.
sets=(--set sweep.base.train.steps=3000 --set sweep.base.train.checkpoint_every=100)
"$grain" run configs/smoke.yaml --out "$work/requeue" --executor "$scheduler" --log-every 10 "${sets[@]}" >"$work/requeue.txt" 2>&1
log=""
for _ in $(seq 3000); do
  log=$(grep -l "step 1550/3000" "$work"/requeue/store/train/.tmp-*/job.log 2>/dev/null | head -1 || true)
  [ -n "$log" ] && break
  sleep 0.1
done
[ -n "$log" ] || { echo "no train job reached step 1550" >&2; exit 1; }
if [ "$scheduler" = slurm ]; then
  id=$(grep -o ", slurm job [0-9]*" "$log" | head -1 | grep -o "[0-9]*$")
  scontrol requeue "$id"
  sleep 1
  scontrol update JobId="$id" StartTime=now  # a requeued job waits two minutes to start again
else
  # Rescheduled: the execd kills the running task and it is queued again (-r y).
  task=$(grep -o ", gridengine job [0-9]* (task [0-9]*)" "$log" | head -1 | tr -cs '0-9' ' ' | awk '{ print $1 "." $2 }')
  qmod -rj "$task"
fi
"$grain" run configs/smoke.yaml --out "$work/requeue" --executor "$scheduler" --log-every 10 "${sets[@]}" --wait \
  --set executor.poll_seconds=1 >>"$work/requeue.txt" 2>&1
hash=$(basename "$(dirname "$log")" | sed 's/^\.tmp-//; s/-[0-9]*$//')
final="$work/requeue/store/train/$hash/job.log"
cp "$final" "$work/requeued_job.log"
last=$(awk '/restart 1/ { exit } /^step / { split($2, s, "/"); n = s[1] } END { print n }' "$final")
resumed=$(grep -o "resumed from the training state at step [0-9]*" "$final" | grep -o "[0-9]*$")
"$grain" --threads 1 run configs/smoke.yaml --out "$work/uninterrupted" --jobs 1 \
  --set sweep.base.train.steps=3000 --set sweep.base.train.checkpoint_every=0 >"$work/uninterrupted.txt" 2>&1
same=$(/usr/bin/python3 - "$work/requeue/store/train/$hash/model.safetensors" \
  "$work/uninterrupted/store/train/$hash/model.safetensors" <<'PY'
import json, struct, sys
def tensors(path):
    data = open(path, "rb").read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    body = data[8 + n:]
    return {k: body[v["data_offsets"][0]:v["data_offsets"][1]] for k, v in header.items() if k != "__metadata__"}
a, b = tensors(sys.argv[1]), tensors(sys.argv[2])
differ = [k for k in a if a[k] != b.get(k)]
print(f"{len(a)} tensors, {sum(len(v) for v in a.values())} bytes, {len(differ)} differ")
PY
)
echo "requeue: train job $hash requeued at step $last (last progress line), resumed at step $resumed: $((last - resumed)) steps redone (checkpoint_every 100); model against the uninterrupted one: $same"
if [ "$scheduler" = slurm ]; then scripts/slurm-down.sh; else scripts/sge-down.sh; fi
