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
  MpmState state =
      simulator.MakeState(Block({0.03, 0.08, 0.25}, {0.07, 0.12, 0.29}, spacing), spacing * spacing * spacing);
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
  ASSERT_EQ(run.status, JobStatus::kOk) << run.reason;
  EXPECT_EQ(run.leaked, 0);
  int inside = 0;
  for (Eigen::Index p = 0; p < run.sand.back().rows(); ++p) {
    inside += simulator.cup().InCavityLocal(simulator.cup().ToLocal({}, run.sand.back().row(p).transpose()));
  }
  EXPECT_EQ(inside, run.particles);
  // At rest: the sand has settled, no particle still moving fast.
  const double settled =
      (run.sand.back() - run.sand[run.sand.size() - 2]).rowwise().norm().maxCoeff() * config.frame_rate;
  EXPECT_LT(settled, 0.05);
}

TEST(MpmTest, TiltingTheCupPast120DegreesPoursTheSandIntoTheContainerNotThroughTheWall) {
  MpmScene scene;
  MpmConfig config = CoarseConfig();
  config.settle_frames = 30;
  config.frames = 300;
  const MpmSimulator simulator(config, scene);
  CupTrajectory tilt;
  for (int t = 0; t < config.frames; ++t) tilt.poses.push_back({std::min(2.2, 2.2 * t / 150.0), 0.0});
  const MpmRun run = simulator.Run(tilt);
  ASSERT_EQ(run.status, JobStatus::kOk) << run.reason;
  EXPECT_EQ(run.leaked, 0);
  const ContainerConfig& box = scene.scene.container;
  int in_container = 0;
  for (Eigen::Index p = 0; p < run.sand.back().rows(); ++p) {
    const Eigen::RowVector3d x = run.sand.back().row(p);
    in_container += x.x() >= 0 && x.x() <= box.size_x && x.y() >= 0 && x.y() <= box.size_y && x.z() < box.size_z;
  }
  EXPECT_GE(in_container, 0.9 * run.particles);
}

// Releases a cylinder of sand (radius 3 cm, height 6 cm) on a rough floor, lets it settle
// for 1 s, and returns the slope of the pile's flank in degrees: a line fitted to the
// highest particle in radial bins between 20 % and 80 % of the pile's radius.
double ReposeAngle(double friction_angle) {
  MpmScene scene;
  scene.cup_present = false;
  scene.container_present = false;
  scene.scene.container.size_x = scene.scene.container.size_y = 0.3;  // room to spread
  scene.scene.cup.start_x = scene.scene.cup.start_y = 0.15;
  scene.scene.container.friction = 1.0;  // a rough floor: the pile does not slide
  MpmConfig config;
  config.dx = 0.01;
  config.sand.friction_angle = friction_angle;
  const MpmSimulator simulator(config, scene);
  const double spacing = config.dx / 2, radius = 0.03, height = 0.06;
  std::vector<Eigen::Vector3d> points;
  for (double x = -radius; x <= radius; x += spacing) {
    for (double y = -radius; y <= radius; y += spacing) {
      for (double z = spacing / 2; z < height; z += spacing) {
        if (x * x + y * y <= radius * radius) points.emplace_back(0.15 + x, 0.15 + y, z);
      }
    }
  }
  Positionsd column(static_cast<Eigen::Index>(points.size()), 3);
  for (size_t i = 0; i < points.size(); ++i) column.row(i) = points[i].transpose();
  MpmState state = simulator.MakeState(column, spacing * spacing * spacing);
  MpmTimings timings;
  const int steps = static_cast<int>(1.0 / simulator.dt());
  for (int step = 0; step < steps; ++step) {
    const std::string failure = simulator.Substep({}, {}, &state, &timings);
    if (!failure.empty()) ADD_FAILURE() << failure;
  }
  const Eigen::VectorXd r =
      ((state.x.col(0).array() - 0.15).square() + (state.x.col(1).array() - 0.15).square()).sqrt();
  const double extent = r.maxCoeff();
  constexpr int kBins = 40;
  std::vector<double> top(kBins, 0);
  for (Eigen::Index p = 0; p < state.x.rows(); ++p) {
    const int bin = std::min(kBins - 1, static_cast<int>(r(p) / extent * kBins));
    top[bin] = std::max(top[bin], state.x(p, 2));
  }
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (int bin = kBins / 5; bin < kBins * 4 / 5; ++bin) {
    const double radius_at = (bin + 0.5) * extent / kBins;
    sx += radius_at, sy += top[bin], sxx += radius_at * radius_at, sxy += radius_at * top[bin], ++n;
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  return std::atan(-slope) * 180 / M_PI;
}

TEST(MpmTest, ColumnCollapseStopsAtASlopeThatGrowsWithTheFrictionAngle) {
  // Measured at dx = 1 cm: 15.0 degrees for a friction angle of 20, 18.2 for 30 (18.6 at
  // dx = 1/160 m). Drucker-Prager MPM sand rests below its friction angle here; the test
  // holds the pile to 0.5 to 1.1 times the friction angle and to a steeper pile for more
  // friction.
  const double loose = ReposeAngle(20), rough = ReposeAngle(30);
  EXPECT_GT(loose, 0.5 * 20);
  EXPECT_LT(loose, 1.1 * 20);
  EXPECT_GT(rough, 0.5 * 30);
  EXPECT_LT(rough, 1.1 * 30);
  EXPECT_GT(rough, loose + 1.0);
}

TEST(MpmTest, SameSeedGivesIdenticalRunsAndAnotherSeedDifferentSand) {
  MpmScene scene;
  MpmConfig config = CoarseConfig();
  config.settle_frames = 5;
  config.frames = 20;
  const CupTrajectory trajectory = MakeTrajectory(TrajectoryFamily::kSinusoidal, 20, 3, scene.scene.limits);
  const MpmRun a = MpmSimulator(config, scene).Run(trajectory);
  const MpmRun b = MpmSimulator(config, scene).Run(trajectory);
  ASSERT_EQ(a.sand.size(), b.sand.size());
  for (size_t f = 0; f < a.sand.size(); ++f) EXPECT_EQ(a.sand[f], b.sand[f]);
  config.seed = 2;
  const MpmRun c = MpmSimulator(config, scene).Run(trajectory);
  EXPECT_NE(a.sand.front(), c.sand.front());
}

}  // namespace
}  // namespace grain
