#include "models/gns/baselines.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "models/gns/evaluate.h"
#include "scene/scene_config.h"

namespace grain {
namespace {

// The cup's motion written out by hand (scene/cup.h: rotate about X through the pivot,
// then translate along Y), independent of Cup::ToWorld.
Eigen::Vector3d MoveWithCup(const CupConfig& cup, double rotation, double translation, const Eigen::Vector3d& p) {
  const Eigen::Vector3d pivot(cup.start_x, cup.start_y, cup.start_z + cup.pivot_height);
  const double c = std::cos(rotation), s = std::sin(rotation);
  const Eigen::Vector3d r = p - pivot;
  return pivot + Eigen::Vector3d(r.x(), c * r.y() - s * r.z(), s * r.y() + c * r.z()) +
         Eigen::Vector3d(0, translation, 0);
}

// Sand glued inside a cup that tilts and slides, and three cup particles.
Trajectory GluedSand(const CupConfig& config, int frames) {
  std::mt19937_64 generator(5);
  std::uniform_real_distribution<double> jitter(-0.01, 0.01);
  const Eigen::Vector3d centre(config.start_x, config.start_y, config.start_z + 0.03);
  std::vector<Eigen::Vector3d> rest;
  for (int i = 0; i < 40; ++i)
    rest.push_back(centre + Eigen::Vector3d(jitter(generator), jitter(generator), jitter(generator)));
  Trajectory truth;
  truth.particle_type.assign(40, 0);
  for (int k = 0; k < 3; ++k) truth.particle_type.push_back(1);
  for (int t = 0; t < frames; ++t) {
    const double rotation = 1.2 * std::sin(0.05 * t), translation = 0.02 * std::sin(0.03 * t);
    Positionsf p(43, 3);
    for (int i = 0; i < 40; ++i)
      p.row(i) = MoveWithCup(config, rotation, translation, rest[i]).cast<float>().transpose();
    for (int k = 0; k < 3; ++k) p.row(40 + k) = Eigen::RowVector3f(0.05f, 0.1f + 0.01f * k, 0.2f);
    truth.position.push_back(p);
    truth.cup_pose.push_back({static_cast<float>(rotation), static_cast<float>(translation)});
  }
  return truth;
}

TEST(BaselinesTest, RigidBaselineReproducesSandGluedToTheCup) {
  const CupConfig config;
  const Cup cup(config);
  const Trajectory truth = GluedSand(config, 60);
  const int start = 5;
  const std::vector<Positionsd> rigid = RigidSand(truth, start, cup);
  ASSERT_EQ(rigid.size(), 60u - start - 1);
  for (size_t k = 0; k < rigid.size(); ++k) {
    const Positionsd actual = SandOf(truth.position[start + 1 + k], truth.particle_type);
    // Float storage of positions and poses: a few micrometres.
    EXPECT_LT((rigid[k] - actual).cwiseAbs().maxCoeff(), 2e-6) << "frame " << start + 1 + k;
  }
}

TEST(BaselinesTest, AtRestKeepsFrameStartAndLosesToRigidOnAMovingCup) {
  const CupConfig config;
  const Cup cup(config);
  const Trajectory truth = GluedSand(config, 60);
  const std::vector<Positionsd> at_rest = AtRestSand(truth, 5);
  const Positionsd start = SandOf(truth.position[5], truth.particle_type);
  for (const Positionsd& frame : at_rest) EXPECT_EQ(frame, start);
  std::vector<Positionsd> actual;
  for (int t = 6; t < 60; ++t) actual.push_back(SandOf(truth.position[t], truth.particle_type));
  const RolloutEvaluation rest = ScoreSandFrames(at_rest, actual, EvaluationOptions{}, true);
  const RolloutEvaluation rigid = ScoreSandFrames(RigidSand(truth, 5, cup), actual, EvaluationOptions{}, true);
  EXPECT_GT(rest.mean_sinkhorn, 100 * std::max(rigid.mean_sinkhorn, 1e-12));
  EXPECT_LT(rigid.final_w2, 1e-5);
}

TEST(BaselinesTest, WithoutACupTheRigidBaselineIsAtRest) {
  Trajectory truth;
  truth.particle_type = {0, 0};
  for (int t = 0; t < 10; ++t) {
    Positionsf p(2, 3);
    p << 0.05f, 0.1f, 0.2f - 0.001f * t, 0.06f, 0.1f, 0.2f - 0.001f * t;
    truth.position.push_back(p);
    truth.cup_pose.push_back({0.3f, 0.0f});
  }
  const Cup cup{CupConfig{}};
  const auto rigid = RigidSand(truth, 2, cup), rest = AtRestSand(truth, 2);
  ASSERT_EQ(rigid.size(), rest.size());
  for (size_t k = 0; k < rest.size(); ++k) EXPECT_EQ(rigid[k], rest[k]);
}

TEST(BaselinesTest, UnpairedScoringComparesCloudsOfDifferentSizesWithoutMse) {
  std::mt19937_64 generator(3);
  std::uniform_real_distribution<double> u(0, 0.1);
  std::vector<Positionsd> predicted, actual;
  for (int t = 0; t < 4; ++t) {
    Positionsd a(30, 3), b(12, 3);
    for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = u(generator);
    for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = u(generator) + 0.05;
    actual.push_back(a);
    predicted.push_back(b);
  }
  EvaluationOptions options;
  options.exact_w2 = false;
  const RolloutEvaluation e = ScoreSandFrames(predicted, actual, options, false);
  EXPECT_TRUE(e.mse.empty());
  EXPECT_TRUE(e.mse_at.empty());
  ASSERT_EQ(e.sinkhorn.size(), 4u);
  for (int t = 0; t < 4; ++t) {
    EXPECT_NEAR(e.sinkhorn[t], SinkhornDivergence(actual[t], predicted[t], options.sinkhorn).value, 1e-15);
    EXPECT_GT(e.sinkhorn[t], 0);
  }
  EXPECT_NEAR(e.final_sinkhorn, e.sinkhorn.back(), 1e-15);
}

}  // namespace
}  // namespace grain
