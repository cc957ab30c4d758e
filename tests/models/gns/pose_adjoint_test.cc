#include "models/gns/pose_adjoint.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace grain {
namespace {

// 14 sand grains in the cavity, beside the wall and above the rim, and 8 cup particles, at
// the rest pose: the start frame of a rollout along poses.
Positionsf StartFrame(const Cup& cup, std::vector<int>* type) {
  const int sand = 14, rigid = 8;
  type->assign(sand + rigid, 0);
  std::fill(type->begin() + sand, type->end(), 1);
  Positionsf start(sand + rigid, 3);
  for (int i = 0; i < sand + rigid; ++i) {
    Eigen::Vector3d local;
    if (i < sand) {
      const double angle = 0.9 * i;
      const double radius = i < 10 ? cup.inner_radius() - 0.002 - 0.003 * (i % 4) : cup.outer_radius() + 0.004;
      const double z = i < 12 ? 0.015 + 0.006 * (i % 5) : cup.height() + 0.006;
      local = Eigen::Vector3d(radius * std::cos(angle), radius * std::sin(angle), z);
    } else {
      const int k = i - sand;
      local =
          Eigen::Vector3d(cup.outer_radius() * std::cos(0.8 * k), cup.outer_radius() * std::sin(0.8 * k), 0.012 * k);
    }
    start.row(i) = cup.ToWorld(CupPose{}, local).transpose().cast<float>();
  }
  return start;
}

LearnedSimulator SmallModel(bool cup_frame, bool cup_features, bool contact) {
  LearnedSimulator model;
  model.features.C = 2;
  model.features.cup = CupConfig{};
  model.features.cup_frame = cup_frame;
  model.features.cup_distance = cup_features;
  model.features.radius = 0.02;
  model.features.lower = Eigen::Vector3d(-0.2, -0.2, -0.2);
  model.features.upper = Eigen::Vector3d(0.3, 0.4, 0.45);
  model.features.vel_mean = Eigen::Vector3d(1e-5, 2e-4, -1e-4);
  model.features.vel_std = Eigen::Vector3d(1e-3, 2e-3, 1.5e-3);
  model.graph.radius = 0.02;
  model.acc_mean = Eigen::Vector3d(0, 1e-5, -1e-4);
  model.acc_std = Eigen::Vector3d(2e-4, 5e-4, 6e-4);
  model.cup_contact = contact ? CupContact::kProject : CupContact::kNone;
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 2;
  std::mt19937_64 generator(7);
  model.network = MakeNetwork(shape, &generator);
  // Outputs of several acceleration stds, so that the sand moves and the contact acts.
  model.network.decoder.weight.back() *= 3.0f;
  return model;
}

// A tilt and a slide, one pose per frame.
std::vector<CupPose> Poses(int frames, double tilt) {
  std::vector<CupPose> poses;
  for (int t = 0; t < frames; ++t) poses.push_back({tilt * (0.01 * t + 0.002 * t * t), 0.0015 * t});
  return poses;
}

// L = sum over the last frame's sand of w . x, w fixed per grain.
Positionsd LossWeights(Eigen::Index rows) {
  std::mt19937_64 generator(3);
  std::normal_distribution<double> normal(0, 1);
  Positionsd w(rows, 3);
  for (Eigen::Index i = 0; i < w.size(); ++i) w.data()[i] = normal(generator);
  w.bottomRows(8).setZero();
  return w;
}

double Loss(const LearnedSimulator& model, const NetworkParameters<double>& network, const CupPlacement& placement,
            const std::vector<CupPose>& poses) {
  const Positionsd last = RolloutAlongPoses<double>(model, network, placement, poses);
  EXPECT_GT(last.rows(), 0);
  return (last.array() * LossWeights(last.rows()).array()).sum();
}

struct Checked {
  int poses = 0;
  double largest = 0;  // the largest |dL/dpose| checked
  PoseRolloutCost cost;
};

Checked CheckPoseGradient(const LearnedSimulator& model, int frames, double tilt, int checkpoint_every = 1) {
  const Cup cup{CupConfig{}};
  std::vector<int> type;
  const CupPlacement placement(StartFrame(cup, &type), type, CupConfig{});
  const NetworkParameters<double> network = model.network.Cast<double>();
  const std::vector<CupPose> poses = Poses(frames, tilt);
  std::vector<CupPose> d_poses;
  Checked checked;
  PoseRolloutOptions options;
  options.checkpoint_every = checkpoint_every;
  RolloutAlongPoses<double>(
      model, network, placement, poses, [](const Positionsd& last) { return LossWeights(last.rows()); }, &d_poses,
      options, nullptr, &checked.cost);
  EXPECT_EQ(d_poses.size(), poses.size());
  const double h = 1e-7;
  for (int t = 0; t < frames; ++t) {
    for (int c = 0; c < 2; ++c) {
      std::vector<CupPose> plus = poses, minus = poses;
      (c == 0 ? plus[t].rotation : plus[t].translation) += h;
      (c == 0 ? minus[t].rotation : minus[t].translation) -= h;
      const double numeric = (Loss(model, network, placement, plus) - Loss(model, network, placement, minus)) / (2 * h);
      const double analytic = c == 0 ? d_poses[t].rotation : d_poses[t].translation;
      EXPECT_NEAR(analytic, numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
          << "frame " << t << (c == 0 ? " rotation" : " translation");
      checked.largest = std::max(checked.largest, std::abs(numeric));
      ++checked.poses;
    }
  }
  return checked;
}

TEST(PoseAdjointTest, TheGradientInTheCupsPosesEqualsCentralDifferencesThroughTheCupsParticles) {
  const Checked c = CheckPoseGradient(SmallModel(false, false, false), 9, 1.0);
  EXPECT_EQ(c.poses, 18);
  EXPECT_GT(c.largest, 1e-2) << "the loss should depend on the poses";
}

TEST(PoseAdjointTest, TheGradientEqualsCentralDifferencesWithCupFeaturesAndTheCupFrame) {
  const Checked c = CheckPoseGradient(SmallModel(true, true, false), 9, 1.0);
  EXPECT_GT(c.largest, 1e-2);
}

TEST(PoseAdjointTest, TheGradientEqualsCentralDifferencesWhereTheContactConstraintMovesGrains) {
  const LearnedSimulator model = SmallModel(true, true, true);
  // The constraint must act on this rollout for the check to cover it.
  const Cup cup{CupConfig{}};
  std::vector<int> type;
  const CupPlacement placement(StartFrame(cup, &type), type, CupConfig{});
  const std::vector<CupPose> poses = Poses(9, 1.0);
  LearnedSimulator without = model;
  without.cup_contact = CupContact::kNone;
  const NetworkParameters<double> network = model.network.Cast<double>();
  const Positionsd with_contact = RolloutAlongPoses<double>(model, network, placement, poses);
  const Positionsd learned_alone = RolloutAlongPoses<double>(without, network, placement, poses);
  ASSERT_GT((with_contact - learned_alone).cwiseAbs().maxCoeff(), 1e-4) << "the contact constraint moved no grain";
  CheckPoseGradient(model, 9, 1.0);
}

TEST(PoseAdjointTest, CheckpointsEveryTenStepsGiveTheSameGradientBitForBitAndHoldFewerFrames) {
  const LearnedSimulator model = SmallModel(true, true, false);
  const Cup cup{CupConfig{}};
  std::vector<int> type;
  const CupPlacement placement(StartFrame(cup, &type), type, CupConfig{});
  const std::vector<CupPose> poses = Poses(30, 0.2);
  const NetworkParameters<double> network = model.network.Cast<double>();
  const auto gradient = [&](int every, PoseRolloutCost* cost) {
    std::vector<CupPose> d;
    PoseRolloutOptions options;
    options.checkpoint_every = every;
    RolloutAlongPoses<double>(
        model, network, placement, poses, [](const Positionsd& last) { return LossWeights(last.rows()); }, &d, options,
        nullptr, cost);
    return d;
  };
  PoseRolloutCost each, every_ten;
  const std::vector<CupPose> a = gradient(1, &each), b = gradient(10, &every_ten);
  ASSERT_EQ(a.size(), b.size());
  for (size_t t = 0; t < a.size(); ++t) {
    EXPECT_EQ(a[t].rotation, b[t].rotation) << t;
    EXPECT_EQ(a[t].translation, b[t].translation) << t;
  }
  // 27 steps: every frame stored, each step taped once; every 10: a window of 3 frames per
  // checkpoint, and each segment's frames recomputed once more.
  EXPECT_EQ(each.forward_steps, 27);
  EXPECT_EQ(each.taped_steps, 27);
  EXPECT_GT(every_ten.forward_steps, 27);
  EXPECT_EQ(every_ten.taped_steps, 27);
  EXPECT_LT(every_ten.peak_frames, each.peak_frames);
}

TEST(PoseAdjointTest, TheFloatRolloutAlongPosesIsRolloutBitForBit) {
  for (const bool contact : {false, true}) {
    const LearnedSimulator model = SmallModel(true, true, contact);
    const Cup cup{CupConfig{}};
    std::vector<int> type;
    const CupPlacement placement(StartFrame(cup, &type), type, CupConfig{});
    const std::vector<CupPose> poses = Poses(12, 1.0);
    std::vector<Positionsf> frames;
    for (const CupPose& pose : poses) frames.push_back(placement.Frame(pose));
    const std::vector<Positionsf> rollout = Rollout(model, frames, type, poses);
    ASSERT_EQ(rollout.size(), frames.size());
    const Positionsf last = RolloutAlongPoses<float>(model, model.network, placement, poses);
    ASSERT_EQ(last.rows(), rollout.back().rows());
    EXPECT_TRUE((last.array() == rollout.back().array()).all()) << "contact " << contact;
  }
}

}  // namespace
}  // namespace grain
