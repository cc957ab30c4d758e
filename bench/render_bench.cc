// Rendering benchmark (issue 6): both views of a 2,000-particle frame at 800 x 600.
#include <random>

#include <benchmark/benchmark.h>

#include "reports/render.h"

namespace grain {
namespace {

void BM_RenderBothViews(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::mt19937_64 generator(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Positionsd sand(n, 3);
  for (int i = 0; i < n; ++i) sand.row(i) << 0.1 * unit(generator), 0.2 * unit(generator), 0.05 * unit(generator);
  const RenderOptions options;
  for (auto _ : state) {
    const Image front = Render({{&sand, {0.85f, 0.65f, 0.3f}}}, View::kFront, options);
    const Image top = Render({{&sand, {0.85f, 0.65f, 0.3f}}}, View::kTop, options);
    benchmark::DoNotOptimize(front.rgb.data());
    benchmark::DoNotOptimize(top.rgb.data());
  }
}

}  // namespace

BENCHMARK(BM_RenderBothViews)->Arg(2000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace grain
