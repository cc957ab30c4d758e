#include "models/gns/features.h"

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
