#include "models/gns/sample.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace grain {
namespace {

TEST(SampleTest, TheLastVelocityNoiseHasTheRequestedStdAndPositionsItsIntegral) {
  // Particles at rest: every input offset is noise. The velocity noise is a random walk of C
  // steps of std sigma / sqrt(C), so its last step has std sigma; the positions integrate it,
  // so the last position's noise has std sigma sqrt((C + 1)(2C + 1) / 6).
  const int n = 2000, C = 5;
  const double sigma = 3e-4;
  std::vector<Positionsf> frames(8, Positionsf::Zero(n, 3));
  std::vector<int> type(n, 0);
  type[0] = 1;  // one rigid particle, never perturbed
  std::mt19937_64 generator(11);
  double velocity_squares = 0, position_squares = 0;
  long long count = 0;
  for (int repeat = 0; repeat < 5; ++repeat) {
    const TrainingSample sample = MakeTrainingSample(frames, type, 5, C, sigma, &generator);
    EXPECT_EQ(sample.history.front().cwiseAbs().maxCoeff(), 0.0f);        // the oldest frame is exact
    EXPECT_EQ(sample.history.back().row(0).cwiseAbs().maxCoeff(), 0.0f);  // rigid: exact
    for (Eigen::Index i = 1; i < n; ++i) {
      velocity_squares += (sample.history[C].row(i) - sample.history[C - 1].row(i)).cast<double>().squaredNorm();
      position_squares += sample.history[C].row(i).cast<double>().squaredNorm();
      count += 3;
    }
  }
  // 29 985 samples each: within 2 %.
  EXPECT_NEAR(std::sqrt(velocity_squares / count), sigma, 0.02 * sigma);
  const double position_std = sigma * std::sqrt((C + 1) * (2 * C + 1) / 6.0);
  EXPECT_NEAR(std::sqrt(position_squares / count), position_std, 0.02 * position_std);
}

TEST(SampleTest, TargetKeepsTheTrueNextDisplacementFromTheNoisyLastPosition) {
  // Constant acceleration a: without noise the target is exactly a. With noise, the target's
  // next velocity is the true one, p[t+1] - p[t] (the next position shifted by the last
  // input's noise, as in Sanchez-Gonzalez et al.), less the noisy last velocity.
  const int n = 50, C = 3;
  const float a = 1e-4f;
  std::vector<Positionsf> frames;
  for (int k = 0; k < 6; ++k) frames.push_back(Positionsf::Constant(n, 3, 0.5f * a * k * k));
  const std::vector<int> type(n, 0);
  std::mt19937_64 generator(12);
  const TrainingSample clean = MakeTrainingSample(frames, type, 4, C, 0.0, &generator);
  EXPECT_LT((clean.acceleration.array() - a).abs().maxCoeff(), 1e-9f);
  const TrainingSample noisy = MakeTrainingSample(frames, type, 4, C, 3e-4, &generator);
  const Positionsf next_velocity = frames[5] - frames[4];  // the true displacement
  const Positionsf last_velocity = noisy.history[C] - noisy.history[C - 1];
  EXPECT_LT((noisy.acceleration - (next_velocity - last_velocity)).cwiseAbs().maxCoeff(), 1e-9f);
}

// train.noise_target: position: Eq. (4) applied to the perturbed history with the restoring
// target lands every particle on its true next position (the velocity target lands it on
// the truth shifted by the last input's noise), and without noise the two targets agree.
TEST(SampleTest, ThePositionTargetIntegratesFromTheNoisyHistoryToTheTrueNextPosition) {
  const int n = 40, C = 4;
  std::vector<Positionsf> frames;
  for (int k = 0; k < 8; ++k) frames.push_back(Positionsf::Constant(n, 3, 1e-3f * k + 2e-5f * k * k));
  const std::vector<int> type(n, 0);
  std::mt19937_64 generator(5);
  const TrainingSample noisy = MakeTrainingSample(frames, type, 5, C, 1e-3, &generator);
  const Positionsf target = PositionRestoringTarget(noisy, frames[6]);
  const Positionsf landed = noisy.history[C] + (noisy.history[C] - noisy.history[C - 1]) + target;
  EXPECT_LT((landed - frames[6]).cwiseAbs().maxCoeff(), 1e-6f);
  const Positionsf by_velocity = noisy.history[C] + (noisy.history[C] - noisy.history[C - 1]) + noisy.acceleration;
  EXPECT_GT((by_velocity - frames[6]).cwiseAbs().maxCoeff(), 1e-4f);  // the noise is left in place
  const TrainingSample clean = MakeTrainingSample(frames, type, 5, C, 0.0, &generator);
  EXPECT_LT((PositionRestoringTarget(clean, frames[6]) - clean.acceleration).cwiseAbs().maxCoeff(), 1e-9f);
}

// train.restore_fraction: the target with fraction f lands each perturbed particle on the
// truth plus (1 - f) of its last input's displacement: a share f of it undone per step.
TEST(SampleTest, ARestoreFractionUndoesThatShareOfTheDisplacementInOneStep) {
  const int n = 30, C = 5;
  std::vector<Positionsf> frames;
  for (int k = 0; k < 9; ++k) frames.push_back(Positionsf::Constant(n, 3, 2e-3f * k - 3e-5f * k * k));
  const std::vector<int> type(n, 0);
  std::mt19937_64 generator(11);
  const TrainingSample noisy = MakeTrainingSample(frames, type, 6, C, 1e-3, &generator);
  const Positionsf displacement = noisy.history[C] - frames[6];
  ASSERT_GT(displacement.cwiseAbs().maxCoeff(), 1e-4f);
  for (double f : {0.0, 0.1, 0.5, 1.0}) {
    const Positionsf target = PositionRestoringTarget(noisy, frames[7], f);
    const Positionsf landed = noisy.history[C] + (noisy.history[C] - noisy.history[C - 1]) + target;
    const Positionsf expected = frames[7] + static_cast<float>(1 - f) * displacement;
    EXPECT_LT((landed - expected).cwiseAbs().maxCoeff(), 1e-6f) << "fraction " << f;
  }
}

// train.offset_std: the offset moves every frame of a sand particle's history by the same
// vector (its velocities unchanged), leaves the cup where it was, has the requested spread,
// and Eq. (4) from the offset history with the offset target lands on the target's position
// plus (1 - fraction) of the offset.
TEST(SampleTest, AnOffsetMovesTheWholeHistoryAndItsTargetUndoesThatShareOfIt) {
  const int n = 4000, C = 3;
  std::vector<Positionsf> frames;
  for (int k = 0; k < 6; ++k) frames.push_back(Positionsf::Constant(n, 3, 0.1f + 2e-3f * k - 4e-5f * k * k));
  std::vector<int> type(n, 0);
  for (int i = 0; i < n; i += 10) type[i] = 1;
  std::mt19937_64 generator(3);
  const TrainingSample clean = MakeTrainingSample(frames, type, 4, C, 0.0, &generator);
  for (double f : {1.0, 0.25}) {
    TrainingSample offset = clean;
    OffsetSample(&offset, type, 1e-3, f, &generator);
    const Positionsf o = offset.history[C] - clean.history[C];
    double sum = 0, sum2 = 0;
    int count = 0;
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k <= C; ++k) {
        const Eigen::RowVector3f moved = offset.history[k].row(i) - clean.history[k].row(i);
        ASSERT_LT((moved - o.row(i)).cwiseAbs().maxCoeff(), 1e-6f) << "particle " << i << " frame " << k;
      }
      if (type[i] != 0) {
        EXPECT_EQ(o.row(i).cwiseAbs().maxCoeff(), 0.0f) << "cup particle " << i;
        continue;
      }
      for (int d = 0; d < 3; ++d) sum += o(i, d), sum2 += static_cast<double>(o(i, d)) * o(i, d), ++count;
    }
    EXPECT_NEAR(sum / count, 0, 5e-5);
    EXPECT_NEAR(std::sqrt(sum2 / count), 1e-3, 3e-5);
    const Positionsf landed = offset.history[C] + (offset.history[C] - offset.history[C - 1]) + offset.acceleration;
    const Positionsf expected = frames[5] + static_cast<float>(1 - f) * o;
    EXPECT_LT((landed - expected).cwiseAbs().maxCoeff(), 1e-6f) << "fraction " << f;
  }
}

// train.offset_axes: acceleration: each axis's offset spread is offset_std times its scale.
TEST(SampleTest, AnOffsetScaledPerAxisHasThatSpreadOnEachAxis) {
  const int n = 6000, C = 2;
  std::vector<Positionsf> frames(5, Positionsf::Constant(n, 3, 0.1f));
  const std::vector<int> type(n, 0);
  std::mt19937_64 generator(4);
  const TrainingSample clean = MakeTrainingSample(frames, type, 3, C, 0.0, &generator);
  TrainingSample offset = clean;
  const Eigen::Vector3d scale(0.1, 1.0, 0.8);
  OffsetSample(&offset, type, 1e-3, 0.3, &generator, scale);
  const Positionsf o = offset.history[C] - clean.history[C];
  for (int d = 0; d < 3; ++d) {
    const double rms = std::sqrt(o.col(d).cast<double>().squaredNorm() / n);
    EXPECT_NEAR(rms, 1e-3 * scale(d), 0.03 * 1e-3 * scale(d)) << "axis " << d;
  }
}

TEST(SampleTest, TheAveragedTargetShiftIsTheHandComputedMeanOfAJitteringConstantAcceleration) {
  // z = a t^2 / 2 + e (-1)^t: each frame's acceleration is a - 4 e (-1)^t; over three
  // frames around t the mean is a + (4 e / 3) (-1)^t, so the shift is (16 e / 3) (-1)^t; over
  // five, a - (4 e / 5) (-1)^t and a shift of (16 e / 5) (-1)^t. The rigid row is not moved.
  Trajectory trajectory;
  trajectory.particle_type = {0, 1};
  const double a = 2e-4, e = 1e-5;
  for (int t = 0; t < 12; ++t) {
    Positionsf p = Positionsf::Zero(2, 3);
    p(0, 2) = static_cast<float>(0.05 + a * t * t / 2 + e * (t % 2 ? -1 : 1));
    p(1, 1) = 0.001f * t * t;
    trajectory.position.push_back(p);
  }
  for (int t : {4, 5}) {
    const double sign = t % 2 ? -1 : 1;
    EXPECT_NEAR(AveragedAccelerationShift(trajectory, t, 1)(0, 2), 16 * e / 3 * sign, 3e-8)
        << t;  // float positions near 0.05 m
    EXPECT_NEAR(AveragedAccelerationShift(trajectory, t, 2)(0, 2), 16 * e / 5 * sign, 3e-8) << t;
    EXPECT_EQ(AveragedAccelerationShift(trajectory, t, 0).cwiseAbs().maxCoeff(), 0.0f);
    EXPECT_EQ(AveragedAccelerationShift(trajectory, t, 2).row(1).cwiseAbs().maxCoeff(), 0.0f);
  }
  // At the trajectory's start the window is the frames it has: t = 1, m = 2 averages frames 1 .. 3,
  // a + 4 e / 3, against frame 1's a + 4 e: a shift of -8 e / 3.
  EXPECT_NEAR(AveragedAccelerationShift(trajectory, 1, 2)(0, 2), -8 * e / 3, 3e-8);
}

}  // namespace
}  // namespace grain
