// Planning benchmarks (issue 5): CMA-ES's own work per iteration (ask and tell, no
// objective) at n = 12, lambda = 20, and a population of MPM rollouts on the smoke scene
// evaluated on 1 and 2 threads.
#include <benchmark/benchmark.h>

#include "common/parallel.h"
#include "planning/cmaes.h"
#include "planning/planner.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/study_file.h"

namespace grain {
namespace {

void BM_CmaesIteration(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), lambda = static_cast<int>(state.range(1));
  CmaesOptions options;
  options.population = lambda;
  options.sigma0 = 0.3;
  Cmaes search(Eigen::VectorXd::Constant(n, 1.0), options);
  std::vector<double> values(lambda);
  for (auto _ : state) {
    search.Ask();
    // A sphere, so that the distribution keeps adapting; its cost is a few ns per point.
    for (int k = 0; k < lambda; ++k) values[k] = search.candidates()[k].squaredNorm();
    search.Tell(values);
    benchmark::DoNotOptimize(search.mean().data());
  }
}

// One CMA-ES population (lambda = 20) of smoke-scene MPM rollouts, 60 frames each (the
// smoke study's scene over the horizon it had when the figures in bench/README.md were
// measured; it now records 300 frames).
void BM_MpmPopulation(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(0)));
  const StudyFile file = LoadStudy(std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml",
                                   {"simulator.frames=60", "planning.problem.horizon=60"});
  const std::unique_ptr<Dynamics> mpm = MakeMpmDynamics(file.study.simulator, StudyScene(file.study));
  const PlanningProblem problem(file.planning.problem, mpm->InitialSand(), mpm.get());
  CmaesOptions options;
  options.population = 20;
  options.sigma0 = 0.2;
  options.lower = problem.Lower();
  options.upper = problem.Upper();
  Cmaes search(Eigen::VectorXd::Zero(12), options);
  search.Ask();
  std::vector<PlanCost> costs(20);
  for (auto _ : state) {
#pragma omp parallel for schedule(dynamic)
    for (int k = 0; k < 20; ++k) costs[k] = problem.Evaluate(problem.RepairRateLimits(search.candidates()[k]));
    benchmark::DoNotOptimize(costs.data());
  }
  SetThreadCount(1);
}

}  // namespace

BENCHMARK(BM_CmaesIteration)->Args({12, 20})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MpmPopulation)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace grain
