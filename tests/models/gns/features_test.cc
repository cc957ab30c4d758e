#include "models/gns/features.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace grain {
namespace {

// Three particles by hand: two sand grains moving at constant velocity, one cup particle.
TEST(FeaturesTest, ThreeParticleSceneGivesTheHandComputedFeatures) {
  FeatureSpec spec;
  spec.C = 2;
  spec.radius = 0.015;
  spec.lower = Eigen::Vector3d(0, 0, 0);
  spec.upper = Eigen::Vector3d(0.1, 0.2, 0.2);
  spec.vel_mean = Eigen::Vector3d(0, 0, -0.001);
  spec.vel_std = Eigen::Vector3d(0.002, 0.002, 0.004);
  std::vector<Positionsf> history(3, Positionsf(3, 3));
  const Eigen::RowVector3f v0(0.001f, 0, -0.002f);
  for (int k = 0; k < 3; ++k) {
    history[k].row(0) = Eigen::RowVector3f(0.005f, 0.1f, 0.05f) + k * v0;  // near the x = 0 wall
    history[k].row(1) = Eigen::RowVector3f(0.012f, 0.1f, 0.05f) + k * v0;
    history[k].row(2) = Eigen::RowVector3f(0.05f, 0.19f, 0.1f);  // the cup, at rest so far
  }
  Positionsf next = history.back();
  next.row(2) += Eigen::RowVector3f(0, 0.003f, 0);  // the cup moves 3 mm in y over the next step
  const std::vector<int> type = {0, 0, 1};
  const Graph graph = BuildRadiusGraph(history.back(), GraphOptions{});
  const Features f = BuildFeatures(history, next, type, graph, spec);
  ASSERT_EQ(f.node.cols(), 3 * 2 + 7 + 3);
  // Velocity history, normalised: ((0.001, 0, -0.002) - mean) / std = (0.5, 0, -0.25), twice.
  for (int k = 0; k < 2; ++k) {
    EXPECT_NEAR(f.node(0, 3 * k + 0), 0.5f, 1e-5);
    EXPECT_NEAR(f.node(0, 3 * k + 1), 0.0f, 1e-5);
    EXPECT_NEAR(f.node(0, 3 * k + 2), -0.25f, 1e-5);
  }
  // Boundaries of particle 0 at x = 0.007: 0.007 / 0.015 from x = 0, the rest clipped to 1.
  EXPECT_NEAR(f.node(0, 6), 0.007f / 0.015f, 1e-5);
  for (int d = 7; d < 12; ++d) EXPECT_EQ(f.node(0, d), 1.0f) << d;
  // The cup particle 0.01 m from y = 0.2: upper - p = 0.01 / 0.015.
  EXPECT_NEAR(f.node(2, 10), 0.01f / 0.015f, 1e-5);
  EXPECT_EQ(f.node(0, 12), 0.0f);
  EXPECT_EQ(f.node(2, 12), 1.0f);
  // Control input: sand 0; cup ((0, 0.003, 0) - mean) / std = (0, 1.5, 0.25).
  EXPECT_EQ(f.node(0, 14), 0.0f);
  EXPECT_NEAR(f.node(2, 13), 0.0f, 1e-5);
  EXPECT_NEAR(f.node(2, 14), 1.5f, 1e-4);
  EXPECT_NEAR(f.node(2, 15), 0.25f, 1e-4);
  // Edges: self edges and 0 <-> 1 (7 mm apart); the cup is alone.
  ASSERT_EQ(graph.edges(), 5u);
  for (size_t e = 0; e < graph.edges(); ++e) {
    if (graph.senders[e] == 1 && graph.receivers[e] == 0) {
      EXPECT_NEAR(f.edge(e, 0), 0.007f / 0.015f, 1e-4);
      EXPECT_NEAR(f.edge(e, 3), 0.007f / 0.015f, 1e-4);
    }
    if (graph.senders[e] == graph.receivers[e]) {
      EXPECT_EQ(f.edge(e, 3), 0.0f);
    }
  }
  // Without control inputs the last three columns are gone.
  spec.control_inputs = false;
  EXPECT_EQ(BuildFeatures(history, next, type, graph, spec).node.cols(), 13);
}

// With a boundary range wider than R the features see the floor and walls farther away;
// the edge features keep R.
TEST(FeaturesTest, ABoundaryRangeScalesTheBoundaryDistancesOnly) {
  FeatureSpec spec;
  spec.C = 1;
  spec.radius = 0.015;
  spec.boundary_range = 0.05;
  spec.upper = Eigen::Vector3d(0.1, 0.2, 0.5);
  std::vector<Positionsf> history(2, Positionsf(2, 3));
  for (int k = 0; k < 2; ++k) {
    history[k].row(0) = Eigen::RowVector3f(0.05f, 0.1f, 0.03f);  // 3 cm above the floor
    history[k].row(1) = Eigen::RowVector3f(0.05f, 0.11f, 0.03f);
  }
  const std::vector<int> type = {0, 0};
  const Graph graph = BuildRadiusGraph(history.back(), GraphOptions{});
  const Features f = BuildFeatures(history, history.back(), type, graph, spec);
  const int column = 3;                                     // after one velocity
  EXPECT_NEAR(f.node(0, column + 2), 0.03f / 0.05f, 1e-6);  // z - 0, over the range
  EXPECT_NEAR(f.node(0, column + 0), 1.0f, 1e-6);           // x: 0.05 / 0.05
  EXPECT_NEAR(f.node(0, column + 4), 1.0f, 1e-6);           // 0.2 - y = 0.1: clipped
  spec.boundary_range = 0;                                  // R: the floor is out of sight
  EXPECT_EQ(BuildFeatures(history, history.back(), type, graph, spec).node(0, column + 2), 1.0f);
  // The edge 1 -> 0 is 0.01 m along y: / R, whatever the boundary range.
  for (size_t e = 0; e < graph.edges(); ++e) {
    if (graph.senders[e] == 1 && graph.receivers[e] == 0)
      EXPECT_NEAR(f.edge(static_cast<Eigen::Index>(e), 1), 0.01f / 0.015f, 1e-5);
  }
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// Points on the surface of the cup's solid (wall and bottom: outer wall, inner wall, rim top,
// the bottom's underside and the cavity's floor), about `step` apart, in the cup frame.
std::vector<Eigen::Vector3d> SampledSolidSurface(const Cup& cup, double step) {
  std::vector<Eigen::Vector3d> points;
  const double r_in = cup.inner_radius(), r_out = cup.outer_radius(), h = cup.height(), t = cup.bottom_thickness();
  const auto ring = [&](double radius, double z) {
    const int around = std::max(8, static_cast<int>(std::ceil(2 * M_PI * radius / step)));
    for (int k = 0; k < around; ++k) {
      const double angle = 2 * M_PI * k / around;
      points.emplace_back(radius * std::cos(angle), radius * std::sin(angle), z);
    }
  };
  for (double z = 0; z <= h + 1e-12; z += step) ring(r_out, z);     // outer wall
  for (double z = t; z <= h + 1e-12; z += step) ring(r_in, z);      // inner wall
  for (double r = r_in; r <= r_out + 1e-12; r += step) ring(r, h);  // rim top
  for (double r = step; r <= r_out + 1e-12; r += step) ring(r, 0);  // underside
  for (double r = step; r <= r_in + 1e-12; r += step) ring(r, t);   // cavity floor
  points.emplace_back(0, 0, 0);
  points.emplace_back(0, 0, t);
  return points;
}

// The cup features' signed distance is the distance to the nearest point of the cup's
// sampled surface (brute force over ~10^5 points 0.5 mm apart), at points outside the solid
// around the posed cup (in the cavity, beside the wall, under the bottom, over the rim),
// within the sampling's resolution; the normal points from that nearest point to the
// particle; and the displacement is where the cup's motion carries the nearest point.
TEST(FeaturesTest, CupDistanceIsTheBruteForceDistanceToTheCupsSampledSurface) {
  CupConfig config;
  const Cup cup(config);
  const double step = 0.0005;
  const std::vector<Eigen::Vector3d> surface = SampledSolidSurface(cup, step);
  ASSERT_GT(surface.size(), 50000u);
  FeatureSpec spec;
  spec.cup_distance = true;
  spec.cup = config;
  spec.radius = 0.015;
  spec.cup_range = 0.03;  // wide enough that most points are inside the range, unclipped
  spec.vel_std = Eigen::Vector3d(0.002, 0.003, 0.004);
  const CupPose pose{0.4, 0.02}, next{0.43, 0.021};
  const PosedCup now = cup.At(pose), then = cup.At(next);
  std::mt19937_64 generator(7);
  std::uniform_real_distribution<double> radius(0, cup.outer_radius() + 0.02), angle(0, 2 * M_PI),
      height(-0.02, cup.height() + 0.02);
  int checked = 0;
  while (checked < 300) {
    const double r = radius(generator), phi = angle(generator);
    const Eigen::Vector3d local(r * std::cos(phi), r * std::sin(phi), height(generator));
    if (cup.SignedDistanceLocal(local) <= 0) continue;  // outside the solid, where sand is
    double nearest = std::numeric_limits<double>::infinity();
    Eigen::Vector3d closest;
    for (const Eigen::Vector3d& q : surface) {
      const double d = (q - local).norm();
      if (d < nearest) nearest = d, closest = q;
    }
    if (nearest >= spec.cup_range) continue;
    const auto f = CupFeaturesAt(cup, now, then, now.ToWorld(local), spec);
    EXPECT_NEAR(f(0) * spec.cup_range, nearest, step) << local.transpose();
    const double w = 1 - nearest / spec.cup_range;
    if (nearest > 4 * step && nearest < 0.8 * spec.cup_range) {
      // The normal, world frame: from the nearest surface point to the particle, faded by w
      // (the sampled point is up to a step off the true one: an angle of about step / distance).
      const Eigen::Vector3d expected = now.rotation * (local - closest).normalized();
      EXPECT_LT((f.segment<3>(1).cast<double>() / (1 - f(0)) - expected).norm(), 1.5 * step / nearest + 0.02)
          << local.transpose();
      // The displacement of that surface point over the step, over vel_std, faded by w.
      const Eigen::Vector3d moved = (then.ToWorld(closest) - now.ToWorld(closest)).array() / spec.vel_std.array();
      EXPECT_LT((f.segment<3>(4).cast<double>() - w * moved).norm(), 0.05 * moved.norm() + 0.02) << local.transpose();
    }
    ++checked;
  }
}

// Far from the cup, and without one, sand sees s = 1 and zeros; the cup's own particles
// always zeros; the node width grows by the 7 cup columns.
TEST(FeaturesTest, CupFeaturesAreOneAndZerosFarFromTheCupAndForItsParticles) {
  FeatureSpec spec;
  spec.C = 1;
  spec.control_inputs = false;
  spec.cup_distance = true;
  EXPECT_EQ(spec.NodeWidth(), 3 + 7 + 7);
  const Cup cup(spec.cup);
  const Eigen::Vector3d far = cup.ToWorld({}, Eigen::Vector3d(0, 0, cup.height() + 0.1));
  const Eigen::Vector3d wall = cup.ToWorld({}, Eigen::Vector3d(cup.outer_radius() - 0.004, 0, 0.05));
  std::vector<Positionsf> history(2, Positionsf(2, 3));
  for (auto& h : history) {
    h.row(0) = far.transpose().cast<float>();
    h.row(1) = wall.transpose().cast<float>();
  }
  const std::vector<int> type = {0, 1};
  const Graph graph = BuildRadiusGraph(history.back(), GraphOptions{});
  const CupMotion motion{{}, {0.1, 0.01}};
  for (const CupMotion* m : {&motion, static_cast<const CupMotion*>(nullptr)}) {
    const Features f = BuildFeatures(history, history.back(), type, graph, spec, m);
    const int column = 3 + 7;
    EXPECT_EQ(f.node(0, column), 1.0f);
    for (int k = 1; k < 7; ++k) EXPECT_EQ(f.node(0, column + k), 0.0f) << k;
    for (int k = 0; k < 7; ++k) EXPECT_EQ(f.node(1, column + k), 0.0f) << k;
  }
}

}  // namespace
}  // namespace grain
