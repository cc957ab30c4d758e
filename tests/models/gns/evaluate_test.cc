#include "models/gns/evaluate.h"

#include <cmath>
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
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  EXPECT_EQ(result.truth_leaked, 1);
}

TEST(EvaluateTest, SeriesCoverEveryPredictedFrameAndHorizonsIndexThem) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = CupTrajectory(cup, 30);
  std::vector<Positionsf> rollout;
  const RolloutEvaluation result = EvaluateRollout(SmallModel(), truth, EvaluationOptions{}, &cup, &rollout);
  ASSERT_EQ(result.status, JobStatus::kOk);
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
  EXPECT_EQ(result.status, JobStatus::kFailed);
  EXPECT_NE(result.reason.find("diverged at step 1"), std::string::npos) << result.reason;
}

// Sand at rest in an upright cup: particle 0 on the bottom (4 mm above it), particle 1 in
// the middle of the cavity, away from every wall; particle 2 a cup particle 6 mm below
// particle 0, so that the graph links them.
Trajectory RestingTrajectory(const Cup& cup, int frames) {
  Trajectory truth;
  truth.particle_type = {0, 0, 1};
  const double bottom = cup.bottom_thickness();
  Positionsf p(3, 3);
  p.row(0) = cup.ToWorld({0, 0}, Eigen::Vector3d(0, 0, bottom + 0.004)).cast<float>().transpose();
  p.row(1) = cup.ToWorld({0, 0}, Eigen::Vector3d(0, 0, bottom + 0.03)).cast<float>().transpose();
  p.row(2) = cup.ToWorld({0, 0}, Eigen::Vector3d(0, 0, bottom - 0.002)).cast<float>().transpose();
  for (int t = 0; t < frames; ++t) {
    truth.position.push_back(p);
    truth.cup_pose.push_back({0.0f, 0.0f});
  }
  return truth;
}

// A model whose every predicted acceleration is acc_mean (acc_std 0): at rest the bias is
// exactly acc_mean in g, and the prediction does not depend on where the sand is, so the
// wall's stiffness is 0 and nothing balances the bias.
TEST(EvaluateTest, TheRestingBiasOfAConstantAccelerationIsThatAccelerationAndItsStiffnessIsZero) {
  const Cup cup{CupConfig{}};
  ASSERT_LT(cup.SignedDistanceLocal(Eigen::Vector3d(0, 0, cup.bottom_thickness() + 0.004)), 0.01);
  ASSERT_GT(cup.SignedDistanceLocal(Eigen::Vector3d(0, 0, cup.bottom_thickness() + 0.03)), 0.01);
  const Trajectory truth = RestingTrajectory(cup, 70);
  LearnedSimulator model = SmallModel();
  model.acc_std = Eigen::Vector3d::Zero();
  const double g = 9.81e-4;  // m per frame^2 at 0.01 s
  model.acc_mean = Eigen::Vector3d(0, 0, -0.25 * g);
  EvaluationOptions options;
  options.exact_w2 = false;
  const RolloutEvaluation result = EvaluateRollout(model, truth, options, &cup);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  EXPECT_EQ(result.resting_samples, 2 * 50);  // both grains over the first 50 frames
  EXPECT_EQ(result.contact_samples, 50);      // the one on the bottom
  EXPECT_NEAR(result.resting_bias_z_g, -0.25, 1e-3);
  EXPECT_NEAR(result.resting_drift, 0.5 * -0.25 * g * 50 * 50, 1e-5);
  EXPECT_NEAR(result.resting_stiffness, 0, 1e-3);
  EXPECT_TRUE(std::isnan(result.resting_balance));
}

// The stiffness is the finite difference of the model's own step: the change of the
// predicted vertical acceleration of the grain on the bottom when the sand's whole history
// is lowered by probe_shift, per metre, computed here from PredictNext directly.
TEST(EvaluateTest, TheWallStiffnessIsTheFiniteDifferenceOfTheStepWhenTheSandIsLowered) {
  const Cup cup{CupConfig{}};
  const Trajectory truth = RestingTrajectory(cup, 70);
  LearnedSimulator model = SmallModel();
  // Responses well above float's resolution at 0.2 m (the random network is weakly sensitive
  // to a 2 mm shift); the rollout held in the scene (the probe steps are not clamped).
  model.acc_std = Eigen::Vector3d::Constant(0.2);
  model.clamp_to_bounds = true;
  EvaluationOptions options;
  options.exact_w2 = false;
  const RolloutEvaluation result = EvaluateRollout(model, truth, options, &cup);
  ASSERT_EQ(result.status, JobStatus::kOk) << result.reason;
  ASSERT_EQ(result.contact_samples, 50);
  const int C = model.features.C;
  const float shift = static_cast<float>(options.probe_shift);
  double expected = 0;
  for (int t = C; t < C + 50; ++t) {
    std::vector<Positionsf> history(truth.position.begin() + (t - C), truth.position.begin() + t + 1),
        lowered = history;
    for (Positionsf& frame : lowered) frame(0, 2) -= shift, frame(1, 2) -= shift;
    CupMotion motion;
    ASSERT_TRUE(CupMotionAt(truth, t, &motion));
    const float a = PredictNext(model, history, truth.position[t + 1], truth.particle_type, nullptr, &motion)(0, 2) -
                    truth.position[t](0, 2);  // at rest: the step is the acceleration
    const float b = PredictNext(model, lowered, truth.position[t + 1], truth.particle_type, nullptr, &motion)(0, 2) -
                    lowered[C](0, 2);
    expected += (static_cast<double>(b) - a) / options.probe_shift / 50;
  }
  ASSERT_GT(std::abs(expected), 1e-3);  // the random network does respond to the shift
  EXPECT_NEAR(result.resting_stiffness, expected, 1e-2 * std::abs(expected));
  EXPECT_NEAR(
      result.resting_balance,
      result.resting_stiffness > 0 ? result.resting_bias_z_g * 9.81e-4 / result.resting_stiffness : std::nan(""), 1e-9);
}

}  // namespace
}  // namespace grain
