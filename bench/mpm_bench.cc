// One MLS-MPM substep with the sand settled in the upright cup (the paper's scene), for
// sand particle counts set by the fill height. Reports particle-substeps per second and
// the share of each phase.
#include <benchmark/benchmark.h>

#include "common/parallel.h"
#include "models/mpm/simulator.h"

namespace grain {
namespace {

void BM_MpmSubstep(benchmark::State& state) {
  SetThreadCount(1);
  MpmConfig config;  // dx = 1/128, the paper's grid
  // Fill heights giving about 350, 700 and 1370 sand particles.
  config.fill_height = state.range(0) == 1370 ? 0.0395 : state.range(0) == 700 ? 0.02 : 0.01;
  const MpmScene scene;
  const MpmSimulator simulator(config, scene);
  MpmState mpm = simulator.MakeState(simulator.SampleSand());
  MpmTimings timings;
  for (int step = 0; step < 500; ++step) simulator.Substep({}, {}, &mpm, &timings);  // settle
  timings = MpmTimings{};
  for (auto _ : state) {
    const std::string failure = simulator.Substep({}, {}, &mpm, &timings);
    if (!failure.empty()) state.SkipWithError(failure.c_str());
  }
  const double total = timings.p2g + timings.grid + timings.g2p + timings.collider;
  state.counters["particles"] = static_cast<double>(mpm.x.rows());
  state.counters["particle_substeps_per_s"] =
      benchmark::Counter(static_cast<double>(mpm.x.rows()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["p2g_share"] = timings.p2g / total;
  state.counters["grid_share"] = timings.grid / total;
  state.counters["g2p_share"] = timings.g2p / total;
  state.counters["collider_share"] = timings.collider / total;
}
BENCHMARK(BM_MpmSubstep)->Arg(350)->Arg(700)->Arg(1370)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace grain
