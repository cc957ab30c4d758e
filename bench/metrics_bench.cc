// Metrics on two independent uniform clouds of N points in a 0.1 x 0.2 x 0.05 m box, the
// clouds bench/peers/ot_peers.py times its peers on (same generator, same seeds: the
// clouds are written to .npy by `grain_bench --write_clouds DIR` for the peers to read).
#include <cstring>
#include <map>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "bench/gns_problems.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "formats/npy.h"
#include "metrics/chamfer.h"
#include "metrics/sinkhorn.h"
#include "metrics/wasserstein.h"

namespace grain {
namespace {

Positionsd BoxCloud(int n, uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double extent[3] = {0.1, 0.2, 0.05};
  Positionsd points(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) points(i, d) = extent[d] * unit(generator);
  }
  return points;
}

struct Clouds {
  Positionsd x, y;
};

const Clouds& CloudsOfSize(int n) {
  static std::map<int, Clouds> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, Clouds{BoxCloud(n, 1000 + n), BoxCloud(n, 2000 + n)}).first;
  return it->second;
}

void SetThreads(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(1)));
  state.counters["threads"] = static_cast<double>(state.range(1));
}

void BM_SinkhornDivergence(benchmark::State& state) {
  const Clouds& clouds = CloudsOfSize(static_cast<int>(state.range(0)));
  SetThreads(state);
  const SinkhornOptions options;  // p = 2, blur 0.05, scaling 0.5, debiased
  double value = 0;
  for (auto _ : state) {
    value = SinkhornDivergence(clouds.x, clouds.y, options).value;
    benchmark::ClobberMemory();
  }
  state.counters["value"] = value;
}

void BM_SinkhornGradient(benchmark::State& state) {
  const Clouds& clouds = CloudsOfSize(static_cast<int>(state.range(0)));
  SetThreads(state);
  const SinkhornOptions options;
  for (auto _ : state) {
    benchmark::DoNotOptimize(SinkhornDivergence(clouds.x, clouds.y, options, true).gradient.data());
  }
}

void BM_ExactW2(benchmark::State& state) {
  const Clouds& clouds = CloudsOfSize(static_cast<int>(state.range(0)));
  SetThreads(state);
  double value = 0;
  for (auto _ : state) {
    value = ExactW2(clouds.x, clouds.y).w2;
    benchmark::ClobberMemory();
  }
  state.counters["value"] = value;
}

void BM_Chamfer(benchmark::State& state) {
  const Clouds& clouds = CloudsOfSize(static_cast<int>(state.range(0)));
  SetThreads(state);
  double value = 0;
  for (auto _ : state) {
    value = ChamferDistance(clouds.x, clouds.y).value;
    benchmark::ClobberMemory();
  }
  state.counters["value"] = value;
}

void Sizes(benchmark::internal::Benchmark* b) {
  for (int n : {500, 1360, 4000}) {
    for (int threads : {1, 2}) b->Args({n, threads});
  }
  // Names read BM_<What>/<N>/<threads>.
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_SinkhornDivergence)->Apply(Sizes);
BENCHMARK(BM_SinkhornGradient)->Apply(Sizes);
BENCHMARK(BM_ExactW2)->Apply(Sizes);
BENCHMARK(BM_Chamfer)->Apply(Sizes);

}  // namespace
}  // namespace grain

int main(int argc, char** argv) {
  grain::RetainFreedMemory();
  // --write_clouds DIR: write the benchmark clouds for the peer script, then exit.
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--write_clouds") == 0) {
      for (int n : {500, 1360, 4000}) {
        const auto& clouds = grain::CloudsOfSize(n);
        const std::string stem = std::string(argv[i + 1]) + "/box_N" + std::to_string(n);
        grain::WritePositions(stem + "_x.npy", clouds.x);
        grain::WritePositions(stem + "_y.npy", clouds.y);
      }
      return 0;
    }
    // --write_gns DIR: write the GNS benchmark graphs for bench/peers/gns_torch.py.
    if (std::strcmp(argv[i], "--write_gns") == 0) {
      grain::WriteGnsProblems(argv[i + 1]);
      return 0;
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
