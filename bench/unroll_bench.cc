// The cost of train.unroll (issue 35): one training sample of the one-step loss (graph,
// features, network forward and backward to the weights) against one k-step unrolled sample
// (models/gns/unroll.h: k forward steps, then k backward steps through the network, the
// features and Eq. (4) to the input frames), at configs/repro.yaml's scale and model: 125
// sand grains in the cup's cavity and 160 cup particles on its wall, the cup tilting and
// sliding, K = 10, C = 5, latent 32, the cup features and the cup frame.
#include <cmath>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/parallel.h"
#include "formats/dataset.h"
#include "models/gns/cup_frame.h"
#include "models/gns/features.h"
#include "models/gns/network.h"
#include "models/gns/rollout.h"
#include "models/gns/unroll.h"
#include "scene/cup.h"

namespace grain {
namespace {

constexpr int kFrames = 24;

// 5 x 5 x 5 sand grains 9 mm apart in the cavity, 160 cup particles on the wall; the cup
// tilts and slides, the sand follows it with a drift of its own.
Trajectory ReproScaleScene(const Cup& cup) {
  std::vector<Eigen::Vector3d> local;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) local.emplace_back(-0.018 + 0.009 * i, -0.018 + 0.009 * j, 0.014 + 0.009 * k);
  const int sand = static_cast<int>(local.size());
  for (int i = 0; i < 160; ++i) {
    const double angle = 2 * 3.14159265358979 * (i % 20) / 20.0;
    local.emplace_back(cup.outer_radius() * std::cos(angle), cup.outer_radius() * std::sin(angle),
                       cup.height() * (i / 20) / 8.0);
  }
  Trajectory trajectory;
  trajectory.particle_type.assign(local.size(), 1);
  std::fill(trajectory.particle_type.begin(), trajectory.particle_type.begin() + sand, 0);
  for (int t = 0; t < kFrames; ++t) {
    const CupPose pose{0.01 * t, 0.001 * t};
    Positionsf p(static_cast<Eigen::Index>(local.size()), 3);
    for (size_t i = 0; i < local.size(); ++i) {
      Eigen::Vector3d x = cup.ToWorld(pose, local[i]);
      if (static_cast<int>(i) < sand) x += Eigen::Vector3d(0, -1e-4 * t * (i % 3), -2e-5 * t * t * (i % 2));
      p.row(static_cast<Eigen::Index>(i)) = x.transpose().cast<float>();
    }
    trajectory.position.push_back(p);
    trajectory.cup_pose.push_back({static_cast<float>(pose.rotation), static_cast<float>(pose.translation)});
  }
  return trajectory;
}

LearnedSimulator ReproScaleModel() {
  LearnedSimulator model;
  model.features.C = 5;
  model.features.cup = CupConfig{};
  model.features.cup_distance = true;
  model.features.cup_frame = true;
  model.features.radius = 0.015;
  model.features.lower = Eigen::Vector3d(0, 0, 0);
  model.features.upper = Eigen::Vector3d(0.1, 0.2, 0.546875);
  model.features.vel_std = Eigen::Vector3d(1e-3, 2e-3, 2e-3);
  model.graph.radius = 0.015;
  model.graph.max_neighbours = 20;
  model.acc_std = Eigen::Vector3d(7e-5, 6.6e-4, 5.7e-4);
  model.clamp_to_bounds = true;
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 32, shape.hidden = 32, shape.K = 10;
  std::mt19937_64 generator(1);
  model.network = MakeNetwork(shape, &generator);
  return model;
}

struct Scene {
  LearnedSimulator model = ReproScaleModel();
  Trajectory trajectory = ReproScaleScene(Cup(CupConfig{}));
};

const Scene& TheScene() {
  static const Scene scene;
  return scene;
}

// One one-step training sample as trainer.cc's SampleLoss computes it: the graph, the
// features, the network's forward pass with its tape and the backward pass to the weights.
void BM_OneStepSample(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(0)));
  const Scene& scene = TheScene();
  const LearnedSimulator& model = scene.model;
  const int t = 8, C = model.features.C;
  const std::vector<Positionsf> history(scene.trajectory.position.begin() + t - C,
                                        scene.trajectory.position.begin() + t + 1);
  CupMotion motion;
  CupMotionAt(scene.trajectory, t, &motion, model.PastPoses());
  NetworkParameters<float> grad = model.network.ZerosLike();
  NetworkTape<float> tape;
  for (auto _ : state) {
    const Graph graph = BuildRadiusGraph(history.back(), model.graph, &scene.trajectory.particle_type);
    const Features features = BuildFeatures(history, scene.trajectory.position[t + 1], scene.trajectory.particle_type,
                                            graph, model.features, &motion);
    const MatrixRows<float> out = NetworkForward(model.network, graph, features.node, features.edge, &tape);
    NetworkBackward(model.network, graph, tape, MatrixRows<float>(out * 0.01f), &grad);
    benchmark::DoNotOptimize(grad.decoder.bias[0].data());
  }
}

// One k-step unrolled sample (train.unroll: k, unroll_target: bounded), the gradient to the
// weights through the model's own predictions.
void BM_UnrolledSample(benchmark::State& state) {
  SetThreadCount(static_cast<int>(state.range(1)));
  const Scene& scene = TheScene();
  const LearnedSimulator& model = scene.model;
  const int t = 8, C = model.features.C, k = static_cast<int>(state.range(0));
  const std::vector<Positionsf> history(scene.trajectory.position.begin() + t - C,
                                        scene.trajectory.position.begin() + t + 1);
  const Positionsf offset = Positionsf::Zero(history.back().rows(), 3);
  NetworkParameters<float> grad = model.network.ZerosLike();
  for (auto _ : state) {
    const float loss =
        UnrolledLoss(model, model.network, scene.trajectory, t, history, k, offset, {}, &grad, nullptr, nullptr, true);
    benchmark::DoNotOptimize(loss);
    benchmark::DoNotOptimize(grad.decoder.bias[0].data());
  }
}

}  // namespace

BENCHMARK(BM_OneStepSample)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
// Args: k, threads.
BENCHMARK(BM_UnrolledSample)->ArgsProduct({{1, 3, 5, 10}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace grain
