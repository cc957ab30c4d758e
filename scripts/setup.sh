#!/usr/bin/env bash
# Installs every Debian package grain needs to build, test and benchmark.
# Idempotent: when all packages are present it does not call apt at all.
#   scripts/setup.sh           # build, test (PyTorch for the GNS oracle), benchmark, peers
#   scripts/setup.sh --peers   # also OpenBLAS, which the PyTorch peer timings use
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake pkg-config git ccache
  # formatting and static checks (scripts/format.sh, scripts/tidy.sh)
  clang-format clang-tidy
  # the fuzz targets (scripts/fuzz.sh): clang with libFuzzer and the sanitizer runtimes
  clang libclang-rt-dev
  # numerics, optimisation
  libeigen3-dev libceres-dev libgoogle-glog-dev libnlopt-cxx-dev libnlopt-dev
  # images, video, off-screen rendering
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-videoio-dev
  libosmesa6-dev
  # config, files, logging, CLI
  libyaml-cpp-dev libhdf5-dev nlohmann-json3-dev libcli11-dev libspdlog-dev
  # the store's manifests: SHA-256 (formats/manifest.h)
  libssl-dev
  # spatial search
  libnanoflann-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # peer comparisons in bench/peers and the dataset read-back test (run with /usr/bin/python3)
  python3-numpy python3-scipy python3-pot python3-h5py
  # tests/oracle/gns_torch_oracle.py and the PyTorch peers
  python3-torch
  # the HTML report's test in headless Chromium
  chromium
  # the Slurm executor's tests: a single-node Slurm (scripts/slurm-up.sh)
  slurm-wlm munge
  # the Grid Engine executor's tests: a single-node Grid Engine (scripts/sge-up.sh)
  gridengine-master gridengine-exec gridengine-client
)
if [ "${1:-}" = "--peers" ]; then
  # Debian's python3-torch calls whatever libblas.so.3 resolves to; the peers load
  # OpenBLAS explicitly (bench/README.md), 20x faster than the reference BLAS.
  packages+=(libopenblas0-pthread)
  # oneDNN, for BM_TileProduct's side-by-side bf16 kernel (bench/bf16_bench.cc)
  packages+=(libdnnl-dev)
fi

# npm for the report's chart libraries (below), from Debian unless the machine has one
# (a Node.js install of its own ships npm, and Debian's npm package would conflict with it).
if ! command -v npm >/dev/null 2>&1; then
  packages+=(npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  # Grid Engine's packages ask for a cell to configure; scripts/sge-up.sh makes its own, so
  # the package is told to make none (and so starts no daemon of its own).
  printf '%s\n' "gridengine-common shared/gridenginemaster string $(hostname -s)" \
    "gridengine-common shared/gridenginecell string default" \
    "gridengine-common shared/gridengineconfig boolean false" | "${sudo_cmd[@]}" debconf-set-selections
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The report's chart libraries (vega, vega-lite, vega-embed), pinned by
# third_party/web/package-lock.json and inlined into each report: nothing is fetched when
# a report is written or opened.
web="$(cd "$(dirname "$0")/.." && pwd)/third_party/web"
if [ ! -f "$web/node_modules/vega-embed/build/vega-embed.min.js" ]; then
  echo "setup: installing the report's chart libraries (npm ci in third_party/web)"
  npm ci --prefix "$web" --no-audit --no-fund --loglevel=error
else
  echo "setup: chart libraries present"
fi
