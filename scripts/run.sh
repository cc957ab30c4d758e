#!/usr/bin/env bash
# The main job: installs what is missing, builds grain, and runs the smoke study
# (configs/smoke.yaml: simulate the pouring trajectories, assemble the datasets, train and
# evaluate the GNS of each sweep point) into out/,
# then measures the example sand distributions with the three metrics.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
build_dir=${BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j "$(nproc)" --target grain

grain="$build_dir/runner/grain"
"$grain" run configs/smoke.yaml --out "${OUT_DIR:-out}"
for metric in sinkhorn w2 chamfer; do
  "$grain" metric "$metric" examples/clouds/heap.npy examples/clouds/layer.npy
done
