#!/usr/bin/env bash
# The main job: installs what is missing, builds grain, and runs the example study.
# Today the study is the three metrics between the example sand distributions.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
build_dir=${BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j "$(nproc)" --target grain

grain="$build_dir/runner/grain"
for metric in sinkhorn w2 chamfer; do
  "$grain" metric "$metric" examples/clouds/heap.npy examples/clouds/layer.npy
done
