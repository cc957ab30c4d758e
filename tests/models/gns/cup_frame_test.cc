#include "models/gns/cup_frame.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "models/gns/rollout.h"
#include "models/gns/sample.h"

namespace grain {
namespace {

// A cup that tilts and slides: rotation 0.004 t + 0.0002 t^2 rad and translation 0.001 t m.
CupPose PoseAt(int t) { return {0.004 * t + 0.0002 * t * t, 0.001 * t}; }

// Sand glued in the cavity (cup-frame points) and the cup's own particles, over `frames`
// frames of that motion.
Trajectory GluedTrajectory(const Cup& cup, int frames, int sand, int rigid) {
  Trajectory trajectory;
  trajectory.particle_type.assign(sand + rigid, 0);
  std::fill(trajectory.particle_type.begin() + sand, trajectory.particle_type.end(), 1);
  std::vector<Eigen::Vector3d> local;
  for (int i = 0; i < sand; ++i) {
    const double angle = 0.7 * i, radius = 0.004 * (i % 5);
    local.emplace_back(radius * std::cos(angle), radius * std::sin(angle), 0.012 + 0.005 * (i % 7));
  }
  for (int i = 0; i < rigid; ++i) {
    local.emplace_back(cup.outer_radius() * std::cos(0.9 * i), cup.outer_radius() * std::sin(0.9 * i), 0.01 * i);
  }
  for (int t = 0; t < frames; ++t) {
    const CupPose pose = PoseAt(t);
    Positionsf p(sand + rigid, 3);
    for (int i = 0; i < sand + rigid; ++i) p.row(i) = cup.ToWorld(pose, local[i]).transpose().cast<float>();
    trajectory.position.push_back(p);
    trajectory.cup_pose.push_back({static_cast<float>(pose.rotation), static_cast<float>(pose.translation)});
  }
  return trajectory;
}

TEST(CupFrameTest, EnvelopeWeightIsOneInsideAndFallsLinearlyToZeroAtTheRange) {
  const Cup cup{CupConfig{}};
  const double R = cup.outer_radius(), h = cup.height(), range = 0.02;
  EXPECT_EQ(EnvelopeWeight(cup, Eigen::Vector3d(0, 0, 0.05), range), 1);                      // in the cavity
  EXPECT_EQ(EnvelopeWeight(cup, Eigen::Vector3d(R - 1e-4, 0, 0.001), range), 1);              // in the wall
  EXPECT_NEAR(EnvelopeWeight(cup, Eigen::Vector3d(R + 0.005, 0, 0.05), range), 0.75, 1e-12);  // 5 mm beside
  EXPECT_NEAR(EnvelopeWeight(cup, Eigen::Vector3d(0, 0, h + 0.01), range), 0.5, 1e-12);       // 1 cm above
  EXPECT_NEAR(EnvelopeWeight(cup, Eigen::Vector3d(0, 0, -0.015), range), 0.25, 1e-12);        // below
  // Beside and above the rim's edge: 3 and 4 mm out, 5 mm away.
  EXPECT_NEAR(EnvelopeWeight(cup, Eigen::Vector3d(0, R + 0.003, h + 0.004), range), 0.75, 1e-12);
  EXPECT_EQ(EnvelopeWeight(cup, Eigen::Vector3d(R + 0.03, 0, 0.05), range), 0);
}

TEST(CupFrameTest, EnvelopeWeightsGradientEqualsCentralDifferences) {
  const Cup cup{CupConfig{}};
  const double range = 0.02, h = 1e-7;
  std::mt19937_64 generator(3);
  std::uniform_real_distribution<double> coordinate(-0.06, 0.16);
  int checked = 0;
  for (int s = 0; s < 400; ++s) {
    const Eigen::Vector3d p(coordinate(generator) * 0.5, coordinate(generator) * 0.5, coordinate(generator));
    Eigen::Vector3d gradient;
    const double w = EnvelopeWeight(cup, p, range, &gradient);
    if (w <= 0.01 || w >= 0.99) continue;  // the kinks at the envelope and at the range
    for (int d = 0; d < 3; ++d) {
      Eigen::Vector3d plus = p, minus = p;
      plus(d) += h, minus(d) -= h;
      const double fd = (EnvelopeWeight(cup, plus, range) - EnvelopeWeight(cup, minus, range)) / (2 * h);
      EXPECT_NEAR(gradient(d), fd, 1e-5 * (1 + std::abs(fd))) << "point " << p.transpose() << " axis " << d;
    }
    ++checked;
  }
  EXPECT_GT(checked, 40);
}

TEST(CupFrameTest, TheCarriedAccelerationOfARotationIsTheHandComputedCentripetalOne) {
  // A cup turning at a constant omega rad/frame about the X axis through its pivot: a grain
  // glued at r from the pivot (in the y-z plane) has g(t+1) - 2 g(t) + g(t-1) = (R(w) + R(-w)
  // - 2 I) r = 2 (cos w - 1) r, and velocities g(j) - g(j-1) = (I - R(-w)) R(-(t-j) w) r.
  CupConfig config;
  const Cup cup(config);
  const double omega = 0.02;
  const int C = 2;
  CupMotion motion{{3 * omega, 0}, {4 * omega, 0}, {{1 * omega, 0}, {2 * omega, 0}}};
  const PosedCup now = cup.At(motion.now);
  const Eigen::Vector3d local(0.01, 0.005, 0.03);
  const Eigen::Vector3d p = now.ToWorld(local);
  Positionsf current(1, 3);
  current.row(0) = p.transpose().cast<float>();
  const CupCarry carry = CupCarryAt(cup, motion, current, {0}, C, 0.015);
  ASSERT_EQ(carry.weight[0], 1.0f);
  const Eigen::Vector3d r = p - now.pivot;
  const Eigen::Vector3d expected = 2 * (std::cos(omega) - 1) * Eigen::Vector3d(0, r.y(), r.z());
  for (int d = 0; d < 3; ++d) EXPECT_NEAR(carry.acceleration(0, d), expected(d), 1e-9) << d;
  const auto rotation = [](double a) {
    Eigen::Matrix3d m;
    m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
    return m;
  };
  for (int k = 1; k <= C; ++k) {
    // Velocity k of the history (frames t - C + k - 1 -> t - C + k), t = 3.
    const int back = C - k;  // frames from the velocity's end to t
    const Eigen::Vector3d v = (Eigen::Matrix3d::Identity() - rotation(-omega)) * rotation(-back * omega) * r;
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(carry.velocity[k - 1](0, d), v(d), 1e-9) << k << " " << d;
  }
}

TEST(CupFrameTest, AZeroNetworkInTheCupFrameCarriesRestingSandRigidly) {
  // The network's output is 0 and acc_mean 0: the relative acceleration is 0, so sand glued
  // in the cavity stays glued over a rollout of a tilting, sliding cup (in the world frame
  // the same network keeps each grain's velocity and the sand leaves the cup's motion).
  const Cup cup{CupConfig{}};
  const int sand = 12, rigid = 6, frames = 60;
  const Trajectory truth = GluedTrajectory(cup, frames, sand, rigid);
  LearnedSimulator model;
  model.features.C = 3;
  model.features.cup = CupConfig{};
  model.features.cup_frame = true;
  model.features.upper = Eigen::Vector3d(0.3, 0.3, 0.4);
  model.features.vel_std = Eigen::Vector3d::Constant(1e-3);
  model.acc_std = Eigen::Vector3d::Constant(1e-4);
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 1;
  std::mt19937_64 generator(1);
  model.network = MakeNetwork(shape, &generator);
  model.network.decoder.weight.back().setZero();
  model.network.decoder.bias.back().setZero();
  const std::vector<Positionsf> out = Rollout(model, truth.position, truth.particle_type, CupPosesOf(truth));
  ASSERT_EQ(out.size(), truth.position.size());
  float worst = 0;
  for (int t = 0; t < frames; ++t) worst = std::max(worst, (out[t] - truth.position[t]).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 2e-5f) << "m off the glued positions over " << frames << " frames";
  // The cup moves 6 cm and turns 0.96 rad: in the world frame the same network drifts far off.
  model.features.cup_frame = false;
  const std::vector<Positionsf> world = Rollout(model, truth.position, truth.particle_type, CupPosesOf(truth));
  EXPECT_GT((world.back() - truth.position.back()).topRows(sand).cwiseAbs().maxCoeff(), 0.01f);
}

TEST(CupFrameTest, VelocityFeaturesOfGluedSandAreTheNormalisedZero) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = GluedTrajectory(cup, 12, 5, 3);
  FeatureSpec spec;
  spec.C = 3;
  spec.cup_frame = true;
  spec.vel_mean = Eigen::Vector3d(1e-4, -2e-4, 3e-4);
  spec.vel_std = Eigen::Vector3d::Constant(1e-3);
  const int t = 7;
  const std::vector<Positionsf> history(truth.position.begin() + t - 3, truth.position.begin() + t + 1);
  CupMotion motion;
  ASSERT_TRUE(CupMotionAt(truth, t, &motion, 3));
  const Graph graph = BuildRadiusGraph(history.back(), GraphOptions{});
  const Features f = BuildFeatures(history, truth.position[t + 1], truth.particle_type, graph, spec, &motion);
  ASSERT_EQ(f.carried.rows(), 8);
  for (int i = 0; i < 5; ++i) {
    for (int c = 0; c < 9; ++c) EXPECT_NEAR(f.node(i, c), -spec.vel_mean(c % 3) / 1e-3, 2e-3) << i << " " << c;
    // The carried acceleration is the glued grain's own.
    const Eigen::RowVector3f a =
        truth.position[t + 1].row(i) - 2 * truth.position[t].row(i) + truth.position[t - 1].row(i);
    EXPECT_LT((f.carried.row(i) - a).norm(), 1e-6f) << i;
  }
  for (int i = 5; i < 8; ++i) EXPECT_EQ(f.carried.row(i).norm(), 0.0f) << "a cup particle is not carried";
}

TEST(CupFrameTest, SandAtRestIsTheHandComputedSetInTheWorldAndRelativeToTheCup) {
  // World: grain 0 still, grain 1 moves 5e-5 then 2e-4 m/frame (not at rest), grain 2 5e-5
  // both frames (at rest at a speed of 1e-4), grain 3 is the cup's.
  Trajectory world;
  world.particle_type = {0, 0, 0, 1};
  Positionsf p0 = Positionsf::Zero(4, 3);
  Positionsf p1 = p0, p2 = p0;
  p1(1, 2) = 5e-5f, p2(1, 2) = 2.5e-4f;
  p1(2, 0) = 5e-5f, p2(2, 0) = 1e-4f;
  p1(3, 1) = 0, p2(3, 1) = 0;
  world.position = {p0, p1, p2};
  EXPECT_EQ(SandAtRest(world, 1, 1e-4, nullptr, 0.015), (std::vector<char>{1, 0, 1, 0}));
  EXPECT_EQ(SandAtRest(world, 1, 4e-5, nullptr, 0.015), (std::vector<char>{1, 0, 0, 0}));
  // In a moving cup: glued sand is at rest relative to it and moving in the world.
  const Cup cup{CupConfig{}};
  const Trajectory glued = GluedTrajectory(cup, 10, 4, 2);
  EXPECT_EQ(SandAtRest(glued, 5, 1e-4, &cup, 0.015), (std::vector<char>{1, 1, 1, 1, 0, 0}));
  EXPECT_EQ(SandAtRest(glued, 5, 1e-4, nullptr, 0.015), (std::vector<char>{0, 0, 0, 0, 0, 0}));
  // The tilt criterion: the effective gravity of each glued grain, gravity less its own
  // acceleration in the recorded frames, against the cup's axis at frame 5 (tilted 0.025 rad);
  // a grain counts at rest under a criterion 0.1 degree above its tilt, not 0.1 below.
  const double gravity = 9.81e-4;  // m per frame^2 at dt = 0.01 s
  const Eigen::Vector3d down = -(cup.At(PoseAt(5)).rotation * Eigen::Vector3d::UnitZ());
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d a =
        (glued.position[6].row(i) - 2 * glued.position[5].row(i) + glued.position[4].row(i)).transpose().cast<double>();
    const Eigen::Vector3d effective = Eigen::Vector3d(0, 0, -gravity) - a;
    const double tilt = std::acos(effective.dot(down) / effective.norm());
    EXPECT_GT(tilt, 0.02) << "grain " << i;  // about the cup's own tilt
    const double margin = 0.1 * M_PI / 180;
    EXPECT_TRUE(SandAtRest(glued, 5, 1e-4, &cup, 0.015, tilt + margin, gravity)[i]) << i << " tilt " << tilt;
    EXPECT_FALSE(SandAtRest(glued, 5, 1e-4, &cup, 0.015, tilt - margin, gravity)[i]) << i << " tilt " << tilt;
  }
}

TEST(CupFrameTest, SandStartingToMoveIsTheHandComputedSetInTheWorldAndRelativeToTheCup) {
  // World: grain 0 still, grain 1 moves 5e-5 then 2e-4 m/frame (starting to move at a speed
  // of 1e-4), grain 2 5e-5 both frames (at rest), grain 3 2e-4 then 5e-5 (stopping), grain 4
  // the cup's.
  Trajectory world;
  world.particle_type = {0, 0, 0, 0, 1};
  Positionsf p0 = Positionsf::Zero(5, 3);
  Positionsf p1 = p0, p2 = p0;
  p1(1, 2) = 5e-5f, p2(1, 2) = 2.5e-4f;
  p1(2, 0) = 5e-5f, p2(2, 0) = 1e-4f;
  p1(3, 1) = 2e-4f, p2(3, 1) = 2.5e-4f;
  p1(4, 1) = 0, p2(4, 1) = 3e-4f;
  world.position = {p0, p1, p2};
  EXPECT_EQ(SandStartingToMove(world, 1, 1e-4, nullptr, 0.015), (std::vector<char>{0, 1, 0, 0, 0}));
  // At 4e-5 grain 2 moves both frames: not starting either.
  EXPECT_EQ(SandStartingToMove(world, 1, 4e-5, nullptr, 0.015), (std::vector<char>{0, 0, 0, 0, 0}));
  // Glued sand is at rest relative to the cup, so none of it starts to move; one grain that
  // leaves the glue at frame 6 (2 mm in the world, far above the speed) does.
  const Cup cup{CupConfig{}};
  Trajectory glued = GluedTrajectory(cup, 10, 4, 2);
  EXPECT_EQ(SandStartingToMove(glued, 5, 1e-4, &cup, 0.015), (std::vector<char>{0, 0, 0, 0, 0, 0}));
  for (size_t j = 6; j < glued.position.size(); ++j) glued.position[j](2, 2) += 2e-3f;
  EXPECT_EQ(SandStartingToMove(glued, 5, 1e-4, &cup, 0.015), (std::vector<char>{0, 0, 1, 0, 0, 0}));
  EXPECT_EQ(SandAtRest(glued, 5, 1e-4, &cup, 0.015), (std::vector<char>{1, 1, 0, 1, 0, 0}));
}

TEST(CupFrameTest, StatisticsOfGluedSandCountItsMotionAsZero) {
  // Every sand grain glued: its relative velocity and acceleration are 0, so the statistics
  // are those of the cup's particles' world motion with the sand's rows as zeros.
  const Cup cup{CupConfig{}};
  const int sand = 6, rigid = 4;
  const Trajectory glued = GluedTrajectory(cup, 20, sand, rigid);
  Trajectory cup_only = glued;
  for (Positionsf& p : cup_only.position) p.topRows(sand).setZero();  // sand that never moves
  const MotionStatistics expected = ComputeMotionStatistics({cup_only});
  const MotionStatistics actual = CupFrameStatistics({glued}, cup, 0.015);
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(actual.vel_mean(d), expected.vel_mean(d), 1e-8);
    EXPECT_NEAR(actual.vel_std(d), expected.vel_std(d), 1e-7);
    EXPECT_NEAR(actual.acc_mean(d), expected.acc_mean(d), 1e-8);
    EXPECT_NEAR(actual.acc_std(d), expected.acc_std(d), 1e-7);
  }
}

TEST(CupFrameTest, RestStatisticsAreTheMomentsOfTheSandSlowerThanTheSpeedByBruteForce) {
  // In the world (no cup given): sand samples whose velocity p[t] - p[t-1] is shorter than
  // the speed, their accelerations' mean and std by a direct sum; in the cup frame, glued
  // sand is at rest with acceleration 0 whatever the cup does.
  const Cup cup{CupConfig{}};
  const int sand = 6, rigid = 4;
  Trajectory trajectory = GluedTrajectory(cup, 20, sand, rigid);
  // Half the sand drifts on its own (some fast, some slow, some at rest).
  for (size_t t = 0; t < trajectory.position.size(); ++t) {
    for (int i = 0; i < sand; i += 2) {
      trajectory.position[t](i, 2) += static_cast<float>(2e-5 * i * t + 1e-6 * t * t);
    }
  }
  // The speed: the median of the sand's, so that about half its samples count.
  std::vector<double> speeds;
  for (size_t t = 1; t + 1 < trajectory.position.size(); ++t)
    for (int i = 0; i < sand; ++i)
      speeds.push_back((trajectory.position[t].row(i) - trajectory.position[t - 1].row(i)).cast<double>().norm());
  std::nth_element(speeds.begin(), speeds.begin() + speeds.size() / 2, speeds.end());
  const double speed = speeds[speeds.size() / 2];
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), squares = Eigen::Vector3d::Zero();
  double count = 0;
  const auto& p = trajectory.position;
  for (size_t t = 1; t + 1 < p.size(); ++t) {
    for (int i = 0; i < sand; ++i) {
      const Eigen::Vector3d v = (p[t].row(i) - p[t - 1].row(i)).transpose().cast<double>();
      if (v.norm() >= speed) continue;
      const Eigen::Vector3d a = (p[t + 1].row(i) - 2 * p[t].row(i) + p[t - 1].row(i)).transpose().cast<double>();
      sum += a, squares += a.cwiseAbs2(), ++count;
    }
  }
  ASSERT_GT(count, 5);
  ASSERT_LT(count, sand * 18.0) << "some sand should be moving";
  const Eigen::Vector3d mean = sum / count;
  const Eigen::Vector3d std = (squares / count - mean.cwiseAbs2()).cwiseMax(0).cwiseSqrt();
  const MotionStatistics world = RestAccelerationStatistics({trajectory}, nullptr, 0.015, speed);
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(world.acc_mean(d), mean(d), 1e-12) << d;
    EXPECT_NEAR(world.acc_std(d), std(d), 1e-9) << d;
  }
  const Trajectory glued = GluedTrajectory(cup, 20, sand, rigid);
  const MotionStatistics relative = RestAccelerationStatistics({glued}, &cup, 0.015, 1e-6);
  EXPECT_LT(relative.acc_mean.norm(), 1e-8);
  EXPECT_LT(relative.acc_std.norm(), 1e-7);
}

TEST(CupFrameTest, RestingSandIsFlaggedAndDecodedWithTheRestingStatistics) {
  // model.rest_statistics: a zero network's output decodes to the resting mean for sand whose
  // last velocity (relative to the cup) is below the speed, to all particles' mean otherwise.
  const Cup cup{CupConfig{}};
  const int sand = 6, rigid = 4, C = 2, t = 6;
  Trajectory trajectory = GluedTrajectory(cup, 12, sand, rigid);
  for (size_t j = 0; j < trajectory.position.size(); ++j) trajectory.position[j](1, 2) += 1e-3f * j;  // grain 1 moves
  LearnedSimulator model;
  model.features.C = C;
  model.features.cup = CupConfig{};
  model.features.cup_frame = true;
  model.features.rest_flag = true;
  model.features.rest_speed = 1e-4;
  model.acc_mean = Eigen::Vector3d(1e-5, 2e-5, -3e-5);
  model.rest_acc_mean = Eigen::Vector3d(-4e-6, 5e-6, 6e-6);
  model.rest_acc_std = Eigen::Vector3d(1e-6, 1e-6, 1e-6);
  const std::vector<Positionsf> history(trajectory.position.begin() + t - C, trajectory.position.begin() + t + 1);
  CupMotion motion;
  ASSERT_TRUE(CupMotionAt(trajectory, t, &motion, model.PastPoses()));
  const Graph graph = BuildRadiusGraph(history.back(), model.graph, &trajectory.particle_type);
  const Features features =
      BuildFeatures(history, trajectory.position[t + 1], trajectory.particle_type, graph, model.features, &motion);
  ASSERT_EQ(features.node.cols(), model.features.NodeWidth());
  for (int i = 0; i < sand + rigid; ++i) {
    const bool resting = i < sand && i != 1;
    EXPECT_EQ(features.resting[i], resting) << i;
    EXPECT_EQ(features.node(i, features.node.cols() - 1), resting ? 1.0f : 0.0f) << i;
  }
  const MatrixRows<float> zero = MatrixRows<float>::Zero(sand + rigid, 3);
  const Positionsf next =
      IntegrateStep(model, history, trajectory.position[t + 1], trajectory.particle_type, zero, features);
  for (int i = 0; i < sand; ++i) {
    const Eigen::Vector3d mean = i == 1 ? model.acc_mean : model.rest_acc_mean;
    for (int d = 0; d < 3; ++d) {
      const double expected = 2.0 * history[C](i, d) - history[C - 1](i, d) + mean(d) + features.carried(i, d);
      EXPECT_NEAR(next(i, d), expected, 2e-7) << i << " " << d;
    }
  }
}

}  // namespace
}  // namespace grain
