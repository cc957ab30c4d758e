#!/usr/bin/env bash
# Issues 14's and 26's speed figures, side by side in one run on this machine (results/precision/):
#   1. BM_GnsForward and BM_GnsTrainStep in fp32 and bf16 at N/latent 285/32 (repro's scale),
#      600/64 and 1945/128, K = 10, 1 and 2 threads (medians of 5);
#   2. one tile's products: Eigen fp32, grain's bf16 kernels (AMX's where the CPU has it,
#      AVX512-BF16's wherever it has that) and oneDNN's matmul
#      (BM_TileProduct, BM_TileWeightGradient), and the cores' peaks (BM_Peak*);
#   3. PyTorch's GNS on the same graphs, fp32 (OpenBLAS) and bf16 autocast (oneDNN), 1 and 2
#      threads (bench/peers/gns_torch.py; needs scripts/setup.sh --peers).
# Writes the raw outputs into $OUT (default results/precision/bench) and prints them.
#   bench/precision_figures.sh [build/bench/grain_bench]
set -euo pipefail
cd "$(dirname "$0")/.."
bench=$(realpath "${1:-build/bench/grain_bench}")
out=$(realpath -m "${OUT:-results/precision/bench}")
mkdir -p "$out"
gns=$(mktemp -d)
trap 'rm -rf "$gns"' EXIT
{
  echo "commit $(git rev-parse --short HEAD); $(nproc) cores; $(lscpu | sed -n 's/^Model name: *//p')"
  "$bench" --version 2>/dev/null | head -1 || true
} | tee "$out/machine.txt"
"$bench" --benchmark_filter='BM_Gns(Forward|TrainStep)/' --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true 2>&1 | grep -E '_median|error' | tee "$out/gns.txt"
"$bench" --benchmark_filter='BM_Tile|BM_Peak' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true 2>&1 |
  grep -E '_median|error' | tee "$out/tiles.txt"
"$bench" --write_gns "$gns"
openblas=/usr/lib/x86_64-linux-gnu/openblas-pthread
: >"$out/torch.txt"
for threads in 1 2; do
  for precision in fp32 bf16; do
    LD_LIBRARY_PATH=$openblas /usr/bin/python3 bench/peers/gns_torch.py --dir "$gns" --threads "$threads" \
      --precision "$precision" | tee -a "$out/torch.txt"
  done
done
