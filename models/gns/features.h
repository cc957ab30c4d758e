#pragma once
// Node and edge features of the GNS (paper Sec. III-B; docs/reference.md, "Graph and features").
#include <array>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "models/gns/graph.h"
#include "models/gns/mlp.h"
#include "scene/cup.h"

namespace grain {

struct FeatureSpec {
  int C = 5;                                        // velocities in the history
  bool control_inputs = true;                       // rigid particles' control input (sand: zeros)
  double radius = 0.015;                            // m, R: scales displacements (and boundary distances)
  double boundary_range = 0;                        // m, scales boundary distances; 0: radius
  Eigen::Vector3d lower = Eigen::Vector3d::Zero();  // m, scene bounds (metadata "bounds")
  Eigen::Vector3d upper = Eigen::Vector3d::Ones();
  Eigen::Vector3d vel_mean = Eigen::Vector3d::Zero(), vel_std = Eigen::Vector3d::Ones();  // per frame
  bool cup_distance = false;  // the cup's shape as input (model.cup_features: distance)
  double cup_range = 0;       // m, scales the cup distance; 0: radius
  CupConfig cup;              // the cup's shape and rest pose, for the cup features and frame
  bool cup_frame = false;     // the sand's motion relative to the cup's (model.frame: cup)
  bool rest_flag = false;     // model.rest_statistics: a node feature, 1 for sand at rest
  double rest_speed = 1e-4;   // m/frame: at rest, the last input velocity (in the model's frame) shorter

  static constexpr int kCupWidth = 7;  // signed distance, normal, displacement of the surface
  // 3 C velocities + 6 boundary distances + 1 type + 3 control (when on) + 7 cup (when on) + 1
  // at rest (when on).
  int NodeWidth() const {
    return 3 * C + 7 + (control_inputs ? 3 : 0) + (cup_distance ? kCupWidth : 0) + (rest_flag ? 1 : 0);
  }
  double CupRange() const { return cup_range > 0 ? cup_range : radius; }
  static constexpr int kEdgeWidth = 4;  // displacement / R and its norm
};

template <class T>
struct FeaturesOf {
  MatrixRows<T> node;  // [N, NodeWidth]
  MatrixRows<T> edge;  // [E, 4]
  // model.frame: cup (with a cup): per particle w times the glued grain's acceleration
  // (cup_frame.h), which the predicted relative acceleration is added to; else empty.
  Positions<T> carried;
  // spec.rest_flag: per particle 1 for sand at rest (its last input velocity, in the model's
  // frame, shorter than spec.rest_speed), the last node column; else empty.
  std::vector<char> resting;
};
using Features = FeaturesOf<float>;

// `history` holds the positions of C + 1 consecutive frames, oldest first, the last being
// the current frame t; `next` the positions at t + 1, of which only the rigid particles are
// read: their control input is their displacement p[t+1] - p[t] (the cup's motion over the
// step being predicted, known from its trajectory), normalised like the velocities.
// Node features, per particle: the C velocities p[k] - p[k-1] normalised by the dataset's
// mean and std; [p - lower, upper - p] / R (or boundary_range) clipped to [-1, 1]; the
// type (0 sand, 1 rigid);
// the control input (sand: 0). Edge features: (p_sender - p_receiver) / R and its norm.
// With spec.cup_distance, each sand particle also gets the cup features (issue 22; the
// moving-body version of the boundary features), from the cup's analytic shape at
// `cup->now`: s, the signed distance to the cup's solid (Cup::SignedDistanceAndNormalLocal)
// over cup_range, clipped to [-1, 1]; w n, the solid's outward unit normal (world frame) at
// the closest surface point q; and w (q(t+1) - q(t)) / vel_std, the displacement of the cup's
// material at q over the step being predicted (`cup->next`, as the control input is), where
// w = clamp(1 - s, 0, 1) fades both to 0 at cup_range. Rigid particles get zeros; without a
// cup (`cup` null: a trajectory without one) sand gets s = 1 and zeros.
// With spec.cup_frame and a cup, each sand particle's velocities are taken less w times the
// velocities of a grain glued to the cup where it is (cup_frame.h), and `carried` holds w
// times that grain's acceleration; `cup->past` must then hold the C poses before t.
// Requires: history.size() == C + 1, all of N rows; particle_type of size N.
struct CupMotion {
  CupPose now, next;          // the cup's pose at t and t + 1
  std::vector<CupPose> past;  // at t - C .. t - 1, oldest first (read by model.frame: cup)
};
// dL/d(each pose of a CupMotion), in rad and m (issue 36: planning by gradients).
struct CupMotionGradient {
  CupPose now, next;
  std::vector<CupPose> past;  // as CupMotion::past
};
// In float (training, rollouts) or double (the gradient checks of unroll.h).
template <class T>
FeaturesOf<T> BuildFeatures(const std::vector<Positions<T>>& history, const Positions<T>& next,
                            const std::vector<int>& particle_type, const Graph& graph, const FeatureSpec& spec,
                            const CupMotion* cup = nullptr);

// The features' adjoint: given dL/d(node features) and dL/d(edge features) of the
// BuildFeatures call with these arguments, adds dL/d(history[k]) to (*d_history)[k] (each
// [N, 3], sized by the caller) and dL/d(next) of the rigid rows (their control inputs) to
// *d_next. Clipped boundary features and the cup features where clipped have gradient 0;
// the cup features' Jacobian in a particle's position is taken by central differences in
// double (their closed form has kinks at the wall's edges); the cup frame's carry is
// differentiated in the particle's position.
// With `d_motion` (sized as `cup`), also adds dL/d(the cup's poses) of the features that read
// them beyond the cup's particles (the cup features, the cup frame's carry, and with
// `d_carried`, dL/d(features.carried), the carried acceleration), by central differences of
// those features in each pose's rotation and translation, in double (issue 36).
template <class T>
void BuildFeaturesBackward(const std::vector<Positions<T>>& history, const std::vector<int>& particle_type,
                           const Graph& graph, const FeatureSpec& spec, const CupMotion* cup,
                           const MatrixRows<T>& d_node, const MatrixRows<T>& d_edge,
                           std::vector<Positions<T>>* d_history, Positions<T>* d_next,
                           CupMotionGradient* d_motion = nullptr, const Positions<T>* d_carried = nullptr);

// The cup features of one point (world, m) when the cup moves `motion`: {s, w n, w d / vel_std},
// as BuildFeatures gives a sand particle.
Eigen::Matrix<float, FeatureSpec::kCupWidth, 1> CupFeaturesAt(const Cup& cup, const PosedCup& now, const PosedCup& next,
                                                              const Eigen::Vector3d& point, const FeatureSpec& spec);
// The same in double (CupFeaturesAt is this, rounded).
Eigen::Matrix<double, FeatureSpec::kCupWidth, 1> CupFeaturesAtDouble(const Cup& cup, const PosedCup& now,
                                                                     const PosedCup& next, const Eigen::Vector3d& point,
                                                                     const FeatureSpec& spec);

}  // namespace grain
