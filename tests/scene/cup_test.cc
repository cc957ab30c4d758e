#include "scene/cup.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/error.h"

namespace grain {
namespace {

TEST(CupTest, WorldAndLocalAreInverseAndThePivotStaysPut) {
  const Cup cup(CupConfig{});
  const CupPose pose{1.1, -0.03};
  const Eigen::Vector3d local(0.01, -0.02, 0.05);
  EXPECT_LT((cup.ToLocal(pose, cup.ToWorld(pose, local)) - local).norm(), 1e-15);
  const Eigen::Vector3d pivot_local = cup.rest_pivot() - cup.rest_origin();
  const Eigen::Vector3d moved = cup.ToWorld({2.0, 0.0}, pivot_local);
  EXPECT_LT((moved - cup.rest_pivot()).norm(), 1e-15);
  // At rest the frame's origin is the configured start.
  EXPECT_LT((cup.ToWorld({}, Eigen::Vector3d::Zero()) - Eigen::Vector3d(0.05, 0.10, 0.21)).norm(), 1e-15);
}

TEST(CupTest, RotationByHalfTurnPutsTheRimBelowThePivot) {
  const Cup cup(CupConfig{});
  const Eigen::Vector3d bottom = cup.ToWorld({M_PI, 0}, Eigen::Vector3d::Zero());
  EXPECT_NEAR(bottom.z(), cup.rest_pivot().z() + 0.10, 1e-12);  // upside down
}

TEST(CupTest, VelocityMatchesFiniteDifferencesOfThePose) {
  const Cup cup(CupConfig{});
  const CupPose pose{0.7, 0.02}, rate{1.3, -0.4};
  const Eigen::Vector3d local(0.02, 0.01, 0.08);
  const Eigen::Vector3d world = cup.ToWorld(pose, local);
  const double h = 1e-7;
  const CupPose plus{pose.rotation + h * rate.rotation, pose.translation + h * rate.translation};
  const CupPose minus{pose.rotation - h * rate.rotation, pose.translation - h * rate.translation};
  const Eigen::Vector3d numeric = (cup.ToWorld(plus, local) - cup.ToWorld(minus, local)) / (2 * h);
  EXPECT_LT((cup.Velocity(pose, rate, world) - numeric).norm(), 1e-7);
}

TEST(CupTest, SignedDistanceIsNegativeInTheWallAndExactInTheCavity) {
  CupConfig config;
  const Cup cup(config);
  const double mid_wall = 0.5 * (cup.inner_radius() + cup.outer_radius());
  EXPECT_NEAR(cup.SignedDistanceLocal({mid_wall, 0, 0.05}), -0.5 * config.wall_thickness, 1e-12);
  // On the axis in the cavity: the nearest surface is the bottom or the inner wall.
  EXPECT_NEAR(cup.SignedDistanceLocal({0, 0, 0.03}), std::min(0.03 - config.wall_thickness, cup.inner_radius()), 1e-12);
  EXPECT_NEAR(cup.SignedDistanceLocal({0, 0, -0.01}), 0.01, 1e-12);  // below the bottom
  EXPECT_TRUE(cup.InCavityLocal({0, 0, 0.05}));
  EXPECT_FALSE(cup.InCavityLocal({0, 0, 0.11}));
  EXPECT_FALSE(cup.InCavityLocal({mid_wall, 0, 0.05}));
}

TEST(CupTest, SurfaceParticlesLieOnTheWallsMidSurfaceAtTheRequestedSpacing) {
  CupConfig config;
  const Cup cup(config);
  const Positionsd particles = cup.SurfaceParticles(config.particle_spacing);
  for (Eigen::Index i = 0; i < particles.rows(); ++i) {
    // In the solid (the top ring sits on the rim), never deeper than the mid-surface.
    const double distance = cup.SignedDistanceLocal(particles.row(i).transpose());
    EXPECT_LE(distance, 1e-12);
    EXPECT_GE(distance, -0.5 * config.wall_thickness - 1e-12);
  }
  // Count close to the mid-surface area over the spacing squared.
  const double radius = 0.5 * (cup.inner_radius() + cup.outer_radius());
  const double area = 2 * M_PI * radius * (config.height - config.wall_thickness / 2) + M_PI * radius * radius;
  const double expected = area / (config.particle_spacing * config.particle_spacing);
  EXPECT_NEAR(particles.rows(), expected, 0.15 * expected);
}

// The count that sizes are checked with is the count placed, at every spacing; a spacing
// whose particles no memory holds is refused before any is placed.
TEST(CupTest, TheCountedSurfaceParticlesAreThePlacedOnesAndATinySpacingIsRefusedAtOnce) {
  CupConfig config;
  const Cup cup(config);
  for (double spacing : {0.02, 0.0124, 0.0062, 0.003, 0.0011}) {
    EXPECT_EQ(cup.SurfaceParticleCount(spacing), static_cast<double>(cup.SurfaceParticles(spacing).rows())) << spacing;
  }
  EXPECT_THROW(cup.SurfaceParticles(1e-7), UserError);
  EXPECT_GT(cup.SurfaceParticleCount(1e-12), 1e20);
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

TEST(CupTest, InTheWallBottomCornerTheDistanceIsToTheNearestExposedFace) {
  CupConfig config;
  const Cup cup(config);
  // 1 mm outside the inner radius, 4 mm up: inside the solid where wall and bottom overlap.
  // Nearest exposed surface: the cavity's corner edge (1 mm in rho, 4 mm in z), not the
  // bottom's top face (which there is inside the wall).
  const Eigen::Vector3d local(cup.inner_radius() + 0.001, 0, 0.004);
  Eigen::Vector3d normal;
  const double distance = cup.SignedDistanceAndNormalLocal(local, &normal);
  const double to_edge = std::hypot(0.001, config.wall_thickness - 0.004);
  EXPECT_NEAR(distance, -std::min({cup.outer_radius() - local.x(), 0.004, to_edge}), 1e-15);
  // Stepping out along the normal by the distance reaches the surface.
  EXPECT_NEAR(cup.SignedDistanceLocal(local - distance * normal), 0, 1e-12);
}

TEST(CupTest, ClosedFormNormalMatchesTheDistanceGradientAndPosedMatchesPose) {
  const Cup cup(CupConfig{});
  std::mt19937_64 generator(3);
  std::uniform_real_distribution<double> coordinate(-0.05, 0.12);
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector3d local(coordinate(generator) * 0.6, coordinate(generator) * 0.6, coordinate(generator));
    Eigen::Vector3d normal;
    const double distance = cup.SignedDistanceAndNormalLocal(local, &normal);
    // The distance is exact: a point at depth d inside is within d of the surface along
    // the normal.
    if (distance < 0) {
      EXPECT_NEAR(cup.SignedDistanceLocal(local - distance * normal), 0, 1e-12);
    }
    // Away from the medial surfaces (where the gradient jumps), finite differences agree.
    Eigen::Vector3d numeric;  // central differences of the distance
    for (int d = 0; d < 3; ++d) {
      Eigen::Vector3d plus = local, minus = local;
      plus(d) += 1e-6;
      minus(d) -= 1e-6;
      numeric(d) = (cup.SignedDistanceLocal(plus) - cup.SignedDistanceLocal(minus)) / 2e-6;
    }
    if ((numeric - normal).norm() < 1e-3) ++checked;
  }
  EXPECT_GT(checked, 1900);
  const CupPose pose{0.8, -0.04};
  const PosedCup posed = cup.At(pose);
  const Eigen::Vector3d local(0.01, 0.02, 0.07);
  EXPECT_LT((posed.ToWorld(local) - cup.ToWorld(pose, local)).norm(), 1e-15);
  EXPECT_LT((posed.ToLocal(cup.ToWorld(pose, local)) - local).norm(), 1e-15);
  const CupPose rate{0.6, 0.3};
  EXPECT_LT((posed.Velocity(rate, posed.ToWorld(local)) - cup.Velocity(pose, rate, posed.ToWorld(local))).norm(),
            1e-15);
}

}  // namespace
}  // namespace grain
