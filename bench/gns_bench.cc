// GNS microbenchmarks (issue 4): the network's forward pass and a training step (forward,
// loss gradient, backward) on uniform random particles in the unit cube with R chosen for
// 15 neighbours on average, and the radius graph. `grain_bench --write_gns DIR` writes the
// same graphs for bench/peers/gns_torch.py.
#include <cmath>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "bench/gns_problems.h"
#include "common/parallel.h"
#include "formats/npy.h"
#include "models/gns/network.h"

namespace grain {

// R for 15 edges per particle on average, self edges included: the ball of volume 15 / n,
// grown until the cube's faces no longer thin the count below 15 n.
GraphOptions FifteenNeighbours(const Positionsf& positions) {
  const double n = static_cast<double>(positions.rows());
  GraphOptions options;
  options.radius = std::cbrt(15.0 / n * 3.0 / (4.0 * std::numbers::pi));
  while (static_cast<double>(BuildRadiusGraph(positions, options).edges()) < 15 * n) options.radius *= 1.005;
  return options;
}

GnsProblem MakeGnsProblem(int n, uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  GnsProblem problem;
  problem.positions.resize(n, 3);
  for (int i = 0; i < problem.positions.size(); ++i) problem.positions.data()[i] = unit(generator);
  problem.graph = BuildRadiusGraph(problem.positions, FifteenNeighbours(problem.positions));
  std::normal_distribution<float> normal;
  problem.node_features.resize(n, 25);
  for (int i = 0; i < problem.node_features.size(); ++i) problem.node_features.data()[i] = normal(generator);
  problem.edge_features.resize(static_cast<Eigen::Index>(problem.graph.edges()), 4);
  for (int i = 0; i < problem.edge_features.size(); ++i) problem.edge_features.data()[i] = normal(generator);
  return problem;
}

void WriteGnsProblems(const std::string& dir) {
  for (int n : {285, 600, 1945}) {
    const GnsProblem problem = MakeGnsProblem(n, 7);
    const std::string stem = dir + "/gns_N" + std::to_string(n);
    const auto write = [&](const std::string& name, const auto& matrix) {
      const Eigen::MatrixXd rows = matrix.template cast<double>();
      const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major = rows;
      WriteNpy(stem + "_" + name + ".npy", row_major.data(),
               {static_cast<size_t>(row_major.rows()), static_cast<size_t>(row_major.cols())});
    };
    write("nodes", problem.node_features);
    write("edges", problem.edge_features);
    const Eigen::Index e = static_cast<Eigen::Index>(problem.graph.edges());
    Eigen::MatrixXi index(e, 2);
    for (Eigen::Index k = 0; k < e; ++k)
      index(k, 0) = problem.graph.senders[k], index(k, 1) = problem.graph.receivers[k];
    write("senders_receivers", index);
  }
}

namespace {

const GnsProblem& ProblemOfSize(int n) {
  static std::map<int, GnsProblem> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, MakeGnsProblem(n, 7)).first;
  return it->second;
}

// Args 4: 0 fp32, 1 bf16 (skipped with the reason where the CPU cannot run bf16 products).
bool UseBf16(benchmark::State& state) {
  if (state.range(4) == 0) return false;
  if (!bf16::Available()) {
    state.SkipWithError(("no bf16 products here: " + bf16::Unavailable()).c_str());
  } else {
    state.SetLabel(bf16::KernelName(bf16::KernelInUse()));
  }
  return true;
}

NetworkShape Shape(int latent, int K) {
  NetworkShape shape;
  shape.latent = latent;
  shape.hidden = latent;
  shape.K = K;
  return shape;
}

void BM_GnsForward(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(3)));
  const GnsProblem& problem = ProblemOfSize(static_cast<int>(state.range(0)));
  const NetworkShape shape = Shape(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  std::mt19937_64 generator(1);
  const NetworkParameters<float> network = MakeNetwork(shape, &generator);
  if (UseBf16(state) && !bf16::Available()) return;
  // A rollout packs its weights once for all its steps (rollout.cc): packed outside the loop.
  std::optional<NetworkPack> pack;
  if (state.range(4) == 1) pack.emplace(PackNetwork(network, false));
  for (auto _ : state) {
    const MatrixRows<float> out = NetworkForward(network, problem.graph, problem.node_features, problem.edge_features,
                                                 static_cast<NetworkTape<float>*>(nullptr), pack ? &*pack : nullptr);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  const double flops = NetworkForwardFlops(shape, problem.positions.rows(), problem.graph.edges());
  state.counters["edges"] = static_cast<double>(problem.graph.edges());
  state.counters["GFLOPs"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_GnsTrainStep(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(3)));
  const GnsProblem& problem = ProblemOfSize(static_cast<int>(state.range(0)));
  const NetworkShape shape = Shape(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  std::mt19937_64 generator(1);
  const NetworkParameters<float> network = MakeNetwork(shape, &generator);
  NetworkParameters<float> grad = network.ZerosLike();
  NetworkTape<float> tape;
  const bool in_bf16 = UseBf16(state);
  if (in_bf16 && !bf16::Available()) return;
  for (auto _ : state) {
    // A training step packs its new weights once (trainer.cc): inside the loop.
    std::optional<NetworkPack> pack;
    if (in_bf16) pack.emplace(PackNetwork(network, true));
    const NetworkPack* packed = pack ? &*pack : nullptr;
    const MatrixRows<float> out =
        NetworkForward(network, problem.graph, problem.node_features, problem.edge_features, &tape, packed);
    // d(sum |out|)/d out, as the L1 loss gives.
    const MatrixRows<float> d_out = out.array().sign();
    NetworkBackward(network, problem.graph, tape, d_out, &grad, packed);
    benchmark::DoNotOptimize(grad.decoder.bias[0].data());
    benchmark::ClobberMemory();
  }
  // Backward: twice the forward's multiply-adds (input and weight gradients).
  const double flops = 3 * NetworkForwardFlops(shape, problem.positions.rows(), problem.graph.edges());
  state.counters["edges"] = static_cast<double>(problem.graph.edges());
  state.counters["GFLOPs"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_RadiusGraph(benchmark::State& state) {
  const GnsProblem& problem = ProblemOfSize(static_cast<int>(state.range(0)));
  const GraphOptions options = FifteenNeighbours(problem.positions);
  size_t edges = 0;
  for (auto _ : state) {
    const Graph graph = BuildRadiusGraph(problem.positions, options);
    edges = graph.edges();
    benchmark::DoNotOptimize(graph.senders.data());
  }
  state.counters["edges"] = static_cast<double>(edges);
}

}  // namespace

// Args: N, latent (= hidden), K, threads, precision (0 fp32, 1 bf16). N = 285 at latent 32 is
// configs/repro.yaml's scale (125 sand and 160 cup particles; its graph has up to 20
// neighbours within R, these 15 on average).
void GnsSizes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int precision : {0, 1}) {
      b->Args({285, 32, 10, threads, precision})
          ->Args({600, 64, 10, threads, precision})
          ->Args({1945, 128, 10, threads, precision});
    }
  }
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_GnsForward)->Apply(GnsSizes);
BENCHMARK(BM_GnsTrainStep)->Apply(GnsSizes);
BENCHMARK(BM_RadiusGraph)->Arg(600)->Arg(1945)->Arg(10000)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace grain
