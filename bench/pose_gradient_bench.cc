// The cost of planning by gradients (issue 36): one rollout of the planner's GNS dynamics
// along 300 poses against one gradient dJ/dz-worth of work, the rollout and its adjoint
// (models/gns/pose_adjoint.h: each step recomputed with its tape from stored positions, then
// run backward to the cup's poses), with every frame stored (k = 1) or a window every k
// steps. At configs/repro.yaml's scale (125 grains, the cup's particles at 12.4 mm: 285 in
// all) and the paper's (1,385 grains 3.9 mm apart and the cup's at 6.2 mm: 1,945), K = 10,
// C = 5, latent 32 (repro's network) with random weights. Counters: frames of positions held
// at once (held_frames) and their MB; the process's peak memory is bench/README.md's
// (/usr/bin/time -v of one benchmark per process).
#include <cmath>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/memory.h"
#include "common/parallel.h"
#include "models/gns/pose_adjoint.h"
#include "scene/cup.h"

namespace grain {
namespace {

struct PlanScene {
  LearnedSimulator model;
  Positionsf start;
  std::vector<int> type;
  CupConfig cup;
  std::vector<CupPose> poses;
};

// `sand` grains on a lattice `step` apart in the cavity (within 25 mm of the axis, from 12 mm
// up), the cup's surface particles at `spacing`, a tilt and a slide over 300 frames.
PlanScene MakePlanScene(int sand, double step, double spacing) {
  PlanScene s;
  s.cup.particle_spacing = spacing;
  const Cup cup(s.cup);
  std::vector<Eigen::Vector3d> local;
  for (int k = 0; static_cast<int>(local.size()) < sand; ++k)
    for (int i = -10; i <= 10; ++i)
      for (int j = -10; j <= 10; ++j) {
        const double x = i * step, y = j * step;
        if (std::hypot(x, y) < 0.025 && static_cast<int>(local.size()) < sand)
          local.emplace_back(x, y, cup.bottom_thickness() + 0.004 + k * step);
      }
  const Positionsd surface = cup.SurfaceParticles(spacing);
  s.start.resize(sand + surface.rows(), 3);
  s.type.assign(static_cast<size_t>(s.start.rows()), 1);
  for (int i = 0; i < sand; ++i) {
    s.type[i] = 0;
    s.start.row(i) = cup.ToWorld(CupPose{}, local[i]).transpose().cast<float>();
  }
  for (Eigen::Index i = 0; i < surface.rows(); ++i)
    s.start.row(sand + i) = cup.ToWorld(CupPose{}, surface.row(i).transpose()).transpose().cast<float>();
  LearnedSimulator& m = s.model;
  m.features.C = 5;
  m.features.cup = s.cup;
  m.features.radius = 0.015;
  m.features.lower = Eigen::Vector3d(-0.15, -0.2, 0.0);
  m.features.upper = Eigen::Vector3d(0.25, 0.4, 0.45);
  m.features.vel_std = Eigen::Vector3d(1e-3, 2e-3, 2e-3);
  m.graph.radius = 0.015;
  m.graph.max_neighbours = 20;
  m.acc_std = Eigen::Vector3d(7e-5, 6.6e-4, 5.7e-4);
  m.clamp_to_bounds = true;
  NetworkShape shape;
  shape.node_in = m.features.NodeWidth(), shape.latent = 32, shape.hidden = 32, shape.K = 10;
  std::mt19937_64 generator(1);
  m.network = MakeNetwork(shape, &generator);
  for (int t = 0; t <= 300; ++t) s.poses.push_back({0.8 * t / 300.0, 0.03 * t / 300.0});
  return s;
}

const PlanScene& SceneOf(int particles) {
  static const PlanScene repro = MakePlanScene(125, 0.0078, 0.0124);
  static const PlanScene paper = MakePlanScene(1385, 0.0039, 0.0062);
  return particles < 1000 ? repro : paper;
}

// Arg 0: 285 (repro) or 1945 (the paper's scale); arg 1: threads.
void BM_PlanRollout(benchmark::State& state) {
  RetainFreedMemory();
  SetThreadCount(static_cast<int>(state.range(1)));
  const PlanScene& s = SceneOf(static_cast<int>(state.range(0)));
  const CupPlacement placement(s.start, s.type, s.cup);
  for (auto _ : state) {
    benchmark::DoNotOptimize(RolloutAlongPoses<float>(s.model, s.model.network, placement, s.poses));
  }
  state.counters["particles"] = static_cast<double>(s.start.rows());
}

// Arg 2: the adjoint's checkpoint_every.
void BM_PlanGradient(benchmark::State& state) {
  RetainFreedMemory();
  SetThreadCount(static_cast<int>(state.range(1)));
  const PlanScene& s = SceneOf(static_cast<int>(state.range(0)));
  const CupPlacement placement(s.start, s.type, s.cup);
  PoseRolloutOptions options;
  options.checkpoint_every = static_cast<int>(state.range(2));
  PoseRolloutCost cost;
  for (auto _ : state) {
    std::vector<CupPose> d_poses;
    cost = {};
    RolloutAlongPoses<float>(
        s.model, s.model.network, placement, s.poses,
        [](const Positionsf& last) { return Positionsf::Ones(last.rows(), 3).eval(); }, &d_poses, options, nullptr,
        &cost);
    benchmark::DoNotOptimize(d_poses);
  }
  state.counters["particles"] = static_cast<double>(s.start.rows());
  state.counters["held_frames"] = static_cast<double>(cost.peak_frames);
  state.counters["held_MB"] = static_cast<double>(cost.peak_frames) * static_cast<double>(s.start.rows()) * 12 / 1e6;
}

BENCHMARK(BM_PlanRollout)->ArgsProduct({{285, 1945}, {1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PlanGradient)->ArgsProduct({{285, 1945}, {1}, {1, 20}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace grain
