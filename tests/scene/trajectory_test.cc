#include "scene/trajectory.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"

namespace grain {
namespace {

TEST(TrajectoryTest, EveryFamilyRespectsBoundsAndRateLimitsFor1000Seeds) {
  const PoseLimits limits;
  for (const auto& [family, name] : EnumNames<TrajectoryFamily>::kNames) {
    for (uint64_t seed = 0; seed < 1000; ++seed) {
      const CupTrajectory trajectory = MakeTrajectory(family, 300, seed, limits);
      ASSERT_EQ(trajectory.poses.size(), 300u);
      EXPECT_EQ(trajectory.poses[0].rotation, 0);
      EXPECT_EQ(trajectory.poses[0].translation, 0);
      for (size_t t = 0; t < trajectory.poses.size(); ++t) {
        const CupPose& pose = trajectory.poses[t];
        ASSERT_LE(std::abs(pose.rotation), limits.max_rotation) << name << " seed " << seed;
        ASSERT_LE(std::abs(pose.translation), limits.max_translation) << name << " seed " << seed;
        if (t == 0) continue;
        const CupPose& previous = trajectory.poses[t - 1];
        ASSERT_LE(std::abs(pose.rotation - previous.rotation), limits.max_rotation_rate * (1 + 1e-12))
            << name << " seed " << seed << " frame " << t;
        ASSERT_LE(std::abs(pose.translation - previous.translation), limits.max_translation_rate * (1 + 1e-12))
            << name << " seed " << seed << " frame " << t;
      }
    }
  }
}

TEST(TrajectoryTest, SameSeedSameTrajectoryOtherSeedAnother) {
  const PoseLimits limits;
  for (TrajectoryFamily family :
       {TrajectoryFamily::kCosineHold, TrajectoryFamily::kSinusoidal, TrajectoryFamily::kLinearTilt,
        TrajectoryFamily::kLinearNoiseThirds, TrajectoryFamily::kNoiseOnly}) {
    const auto a = MakeTrajectory(family, 300, 7, limits), b = MakeTrajectory(family, 300, 7, limits);
    const auto c = MakeTrajectory(family, 300, 8, limits);
    double same = 0, different = 0;
    for (int t = 0; t < 300; ++t) {
      same += std::abs(a.poses[t].rotation - b.poses[t].rotation) +
              std::abs(a.poses[t].translation - b.poses[t].translation);
      different += std::abs(a.poses[t].rotation - c.poses[t].rotation) +
                   std::abs(a.poses[t].translation - c.poses[t].translation);
    }
    EXPECT_EQ(same, 0) << ToString(family);
    EXPECT_GT(different, 0) << ToString(family);
  }
  EXPECT_FALSE(MakeTrajectory(TrajectoryFamily::kNoCup, 10, 1, limits).cup_present);
}

TEST(TrajectoryTest, FamiliesTiltTheCupFarEnoughToPour) {
  // The pouring families tilt past 1.5 rad (about 90 degrees, where the sand pours) for
  // most seeds.
  const PoseLimits limits;
  for (TrajectoryFamily family : {TrajectoryFamily::kCosineHold, TrajectoryFamily::kSinusoidal,
                                  TrajectoryFamily::kLinearTilt, TrajectoryFamily::kLinearNoiseThirds}) {
    int pours = 0;
    for (uint64_t seed = 0; seed < 100; ++seed) {
      double largest = 0;
      for (const CupPose& pose : MakeTrajectory(family, 300, seed, limits).poses) {
        largest = std::max(largest, std::abs(pose.rotation));
      }
      pours += largest > 1.5;
    }
    EXPECT_GE(pours, 80) << ToString(family);
  }
}

TEST(TrajectoryTest, ViaPointTrajectoryStartsAtRestAndPassesThroughItsKnots) {
  const std::vector<CupPose> via = {{0.3, 0.01}, {0.9, 0.02}, {1.6, -0.01}, {2.2, 0.0}, {2.5, 0.03}, {2.6, 0.05}};
  const std::vector<CupPose> poses = ViaPointTrajectory(via, 300);
  ASSERT_EQ(poses.size(), 301u);
  EXPECT_EQ(poses[0].rotation, 0);
  EXPECT_EQ(poses[0].translation, 0);
  for (int k = 1; k <= 6; ++k) {
    EXPECT_NEAR(poses[50 * k].rotation, via[k - 1].rotation, 1e-15);
    EXPECT_NEAR(poses[50 * k].translation, via[k - 1].translation, 1e-15);
  }
}

TEST(TrajectoryTest, EveryFamilyHasOneNameThatReadsBackAsIt) {
  TrajectoryFamily family = TrajectoryFamily::kNoCup;
  EXPECT_FALSE(EnumFromString("spiral", &family));
  EXPECT_EQ(EnumChoices<TrajectoryFamily>(),
            "cosine_hold, sinusoidal, linear_tilt, linear_noise_thirds, noise_only or no_cup");
  for (const auto& [value, name] : EnumNames<TrajectoryFamily>::kNames) {
    ASSERT_TRUE(EnumFromString(name, &family));
    EXPECT_EQ(family, value);
    EXPECT_EQ(ToString(value), name);
  }
}

}  // namespace
}  // namespace grain
