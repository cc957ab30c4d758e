#pragma once
// Node and edge features of the GNS (paper Sec. III-B; docs/reference.md, "Graph and features").
#include <array>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "models/gns/graph.h"
#include "models/gns/mlp.h"

namespace grain {

struct FeatureSpec {
  int C = 5;                                        // velocities in the history
  bool control_inputs = true;                       // rigid particles' control input (sand: zeros)
  double radius = 0.015;                            // m, R: scales displacements (and boundary distances)
  double boundary_range = 0;                        // m, scales boundary distances; 0: radius
  Eigen::Vector3d lower = Eigen::Vector3d::Zero();  // m, scene bounds (metadata "bounds")
  Eigen::Vector3d upper = Eigen::Vector3d::Ones();
  Eigen::Vector3d vel_mean = Eigen::Vector3d::Zero(), vel_std = Eigen::Vector3d::Ones();  // per frame

  // 3 C velocities + 6 boundary distances + 1 type + 3 control (when on).
  int NodeWidth() const { return 3 * C + 7 + (control_inputs ? 3 : 0); }
  static constexpr int kEdgeWidth = 4;  // displacement / R and its norm
};

struct Features {
  MatrixRows<float> node;  // [N, NodeWidth]
  MatrixRows<float> edge;  // [E, 4]
};

// `history` holds the positions of C + 1 consecutive frames, oldest first, the last being
// the current frame t; `next` the positions at t + 1, of which only the rigid particles are
// read: their control input is their displacement p[t+1] - p[t] (the cup's motion over the
// step being predicted, known from its trajectory), normalised like the velocities.
// Node features, per particle: the C velocities p[k] - p[k-1] normalised by the dataset's
// mean and std; [p - lower, upper - p] / R (or boundary_range) clipped to [-1, 1]; the
// type (0 sand, 1 rigid);
// the control input (sand: 0). Edge features: (p_sender - p_receiver) / R and its norm.
// Requires: history.size() == C + 1, all of N rows; particle_type of size N.
Features BuildFeatures(const std::vector<Positionsf>& history, const Positionsf& next,
                       const std::vector<int>& particle_type, const Graph& graph, const FeatureSpec& spec);

}  // namespace grain
