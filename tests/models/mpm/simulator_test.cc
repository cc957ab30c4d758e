#include "models/mpm/simulator.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace grain {
namespace {

constexpr double kGravity = 9.81;

// A block of sand on a lattice, `spacing` apart.
Positionsd Block(const Eigen::Vector3d& low, const Eigen::Vector3d& high, double spacing) {
  std::vector<Eigen::Vector3d> points;
  for (double x = low.x(); x < high.x(); x += spacing) {
    for (double y = low.y(); y < high.y(); y += spacing) {
      for (double z = low.z(); z < high.z(); z += spacing) points.emplace_back(x, y, z);
    }
  }
  Positionsd result(static_cast<Eigen::Index>(points.size()), 3);
  for (size_t i = 0; i < points.size(); ++i) result.row(i) = points[i].transpose();
  return result;
}

MpmConfig CoarseConfig() {
  MpmConfig config;
  config.dx = 1.0 / 64;
  return config;
}

TEST(MpmTest, FreeFallFollowsHalfGTSquaredAndMomentumGrowsByMassTimesGT) {
  MpmScene scene;
  scene.cup_present = false;
  scene.container_present = false;
  const MpmConfig config = CoarseConfig();
  const MpmSimulator simulator(config, scene);
  const double spacing = config.dx / 2;
  MpmState state = simulator.MakeState(Block({0.03, 0.08, 0.25}, {0.07, 0.12, 0.29}, spacing), spacing * spacing * spacing);
  const double z0 = state.x.col(2).mean();
  const double mass = state.particle_mass * state.x.rows();
  MpmTimings timings;
  const int steps = static_cast<int>(std::round(0.15 / simulator.dt()));  // 11 cm of fall
  for (int step = 1; step <= steps; ++step) {
    ASSERT_EQ(simulator.Substep({}, {}, &state, &timings), "");
    if (step == 1) {
      double grid_mass = 0;
      for (int node : state.active) grid_mass += state.grid_mass[node];
      EXPECT_NEAR(grid_mass, mass, 1e-12 * mass);  // B-splines are a partition of unity
    }
  }
  const double t = state.time;
  const double drop = 0.5 * kGravity * t * t;
  EXPECT_NEAR(z0 - state.x.col(2).mean(), drop, 0.005 * drop);
  const Eigen::Vector3d momentum = state.particle_mass * state.v.colwise().sum().transpose();
  EXPECT_NEAR(momentum.z(), -mass * kGravity * t, 1e-9 * mass * kGravity * t);
  EXPECT_NEAR(momentum.x(), 0, 1e-12);
  EXPECT_NEAR(momentum.y(), 0, 1e-12);
}

TEST(MpmTest, UprightCupHeldStillForTwoSecondsKeepsEverySandParticle) {
  MpmScene scene;
  MpmConfig config = CoarseConfig();
  config.settle_frames = 0;
  config.frames = 200;  // 2 s at 100 Hz
  const MpmSimulator simulator(config, scene);
  CupTrajectory still;
  still.poses.assign(200, CupPose{});
  const MpmRun run = simulator.Run(still);
  ASSERT_EQ(run.status, "ok") << run.reason;
  EXPECT_EQ(run.leaked, 0);
  int inside = 0;
  for (Eigen::Index p = 0; p < run.sand.back().rows(); ++p) {
    inside += simulator.cup().InCavityLocal(simulator.cup().ToLocal({}, run.sand.back().row(p).transpose()));
  }
  EXPECT_EQ(inside, run.particles);
  // At rest: the sand has settled, no particle still moving fast.
  const double settled = (run.sand.back() - run.sand[run.sand.size() - 2]).rowwise().norm().maxCoeff() * config.frame_rate;
  EXPECT_LT(settled, 0.05);
}

}  // namespace
}  // namespace grain
