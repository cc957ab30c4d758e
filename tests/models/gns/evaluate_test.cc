#include "models/gns/evaluate.h"

#include <random>

#include <gtest/gtest.h>

#include "scene/scene_config.h"

namespace grain {
namespace {

LearnedSimulator SmallModel() {
  std::mt19937_64 generator(2);
  LearnedSimulator model;
  model.features.C = 2;
  model.features.upper = Eigen::Vector3d(0.1, 0.2, 0.3);
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 1;
  model.network = MakeNetwork(shape, &generator);
  model.acc_std = Eigen::Vector3d::Constant(1e-5);
  return model;
}

// Two sand particles in the cup's cavity at rest and one cup particle. Over the frames,
// particle 0 moves sideways out through the wall, particle 1 rises above the rim and then
// leaves sideways (a pour).
Trajectory CupTrajectory(const Cup& cup, int frames) {
  Trajectory truth;
  truth.particle_type = {0, 0, 1};
  const Eigen::Vector3d axis = cup.ToWorld({0, 0}, Eigen::Vector3d(0, 0, 0.05));
  for (int t = 0; t < frames; ++t) {
    const double s = static_cast<double>(t) / (frames - 1);
    Positionsf p(3, 3);
    p.row(0) = (axis + Eigen::Vector3d(0, 0.08 * s, 0)).cast<float>().transpose();
    const double rise = std::min(1.0, 2 * s), out = std::max(0.0, 2 * s - 1);
    p.row(1) = (axis + Eigen::Vector3d(0, 0.08 * out, 0.08 * rise)).cast<float>().transpose();
    p.row(2) = (axis + Eigen::Vector3d(0, -0.03, 0)).cast<float>().transpose();
    truth.position.push_back(p);
    truth.cup_pose.push_back({0.0f, 0.0f});
  }
  return truth;
}

TEST(EvaluateTest, LeakageCountsTheParticleThroughTheWallNotTheOnePouredOverTheRim) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = CupTrajectory(cup, 40);
  EvaluationOptions options;
  options.exact_w2 = false;
  const RolloutEvaluation result = EvaluateRollout(SmallModel(), truth, options, &cup);
  ASSERT_EQ(result.status, "ok") << result.reason;
  EXPECT_EQ(result.truth_leaked, 1);
}

TEST(EvaluateTest, SeriesCoverEveryPredictedFrameAndHorizonsIndexThem) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = CupTrajectory(cup, 30);
  std::vector<Positionsf> rollout;
  const RolloutEvaluation result = EvaluateRollout(SmallModel(), truth, EvaluationOptions{}, &cup, &rollout);
  ASSERT_EQ(result.status, "ok");
  EXPECT_EQ(result.steps, 30 - 3);
  ASSERT_EQ(result.sinkhorn.size(), 27u);
  ASSERT_EQ(result.mse.size(), 27u);
  ASSERT_EQ(result.mse_at.size(), 4u);  // 1, 5, 10, 20 within 27 steps
  EXPECT_EQ(result.mse_at[3].first, 20);
  EXPECT_EQ(result.mse_at[3].second, result.mse[19]);
  // MSE of the first predicted frame by hand: the two sand rows, three axes.
  double sum = 0;
  for (int i = 0; i < 2; ++i) sum += (rollout[3].row(i) - truth.position[3].row(i)).cast<double>().squaredNorm();
  EXPECT_NEAR(result.mse[0], sum / 6, 1e-15);
  EXPECT_EQ(result.final_sinkhorn, result.sinkhorn.back());
  double mean = 0;
  for (double s : result.sinkhorn) mean += s / 27;
  EXPECT_NEAR(result.mean_sinkhorn, mean, 1e-15);
  EXPECT_GT(result.final_w2, 0);
}

TEST(EvaluateTest, ARolloutThatDivergesIsRecordedFailedNotACrash) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = CupTrajectory(cup, 40);
  LearnedSimulator model = SmallModel();
  model.acc_std = Eigen::Vector3d::Constant(1e6);  // accelerations of kilometres per frame
  const RolloutEvaluation result = EvaluateRollout(model, truth, EvaluationOptions{}, &cup);
  EXPECT_EQ(result.status, "failed");
  EXPECT_NE(result.reason.find("diverged at step 1"), std::string::npos) << result.reason;
}

}  // namespace
}  // namespace grain
