#include "models/gns/features.h"

#include <algorithm>
#include <optional>

#include "common/error.h"
#include "models/gns/cup_frame.h"

namespace grain {

Eigen::Matrix<double, FeatureSpec::kCupWidth, 1> CupFeaturesAtDouble(const Cup& cup, const PosedCup& now,
                                                                     const PosedCup& next, const Eigen::Vector3d& point,
                                                                     const FeatureSpec& spec) {
  const Eigen::Vector3d local = now.ToLocal(point);
  Eigen::Vector3d normal;
  const double distance = cup.SignedDistanceAndNormalLocal(local, &normal);
  const double s = distance / spec.CupRange();
  const double w = std::clamp(1 - s, 0.0, 1.0);
  // The closest point of the solid's surface, carried by the cup over the step.
  const Eigen::Vector3d surface = local - distance * normal;
  const Eigen::Vector3d displacement = next.ToWorld(surface) - now.ToWorld(surface);
  Eigen::Matrix<double, FeatureSpec::kCupWidth, 1> out;
  out(0) = std::clamp(s, -1.0, 1.0);
  out.segment<3>(1) = w * (now.rotation * normal);
  out.segment<3>(4) = (w * displacement.array() / spec.vel_std.array()).matrix();
  return out;
}

Eigen::Matrix<float, FeatureSpec::kCupWidth, 1> CupFeaturesAt(const Cup& cup, const PosedCup& now, const PosedCup& next,
                                                              const Eigen::Vector3d& point, const FeatureSpec& spec) {
  return CupFeaturesAtDouble(cup, now, next, point, spec).cast<float>();
}

namespace {

// The cup posed at t and t + 1 when the features read it (its shape features or frame).
struct PosedMotion {
  std::optional<Cup> cup;
  PosedCup now, then;
  PosedMotion(const FeatureSpec& spec, const CupMotion* motion) {
    if ((spec.cup_distance || spec.cup_frame) && motion != nullptr) {
      cup.emplace(spec.cup);
      now = cup->At(motion->now);
      then = cup->At(motion->next);
    }
  }
};

// Pose j of a motion, in the order past (oldest first), now, next; its rotation (c = 0) or
// translation (c = 1).
template <class Motion>
double& PoseScalar(Motion& motion, size_t j, int c) {
  CupPose& pose = j < motion.past.size() ? motion.past[j] : j == motion.past.size() ? motion.now : motion.next;
  return c == 0 ? pose.rotation : pose.translation;
}

// Adds to *d_motion the central differences of value(motion) in each scalar of the poses
// from the `first`-th on (the past's poses come first).
template <class Value>
void AddPoseDifferences(const CupMotion& motion, size_t first, const Value& value, CupMotionGradient* d_motion) {
  constexpr double kStep = 1e-7;  // rad, m
  for (size_t j = first; j < motion.past.size() + 2; ++j) {
    for (int c = 0; c < 2; ++c) {
      CupMotion plus = motion, minus = motion;
      PoseScalar(plus, j, c) += kStep;
      PoseScalar(minus, j, c) -= kStep;
      PoseScalar(*d_motion, j, c) += (value(plus) - value(minus)) / (2 * kStep);
    }
  }
}

// The cup features' and the carry's share of dL/d(the cup's poses) (BuildFeaturesBackward's
// d_motion): central differences of the features that read the poses, each weighted by its
// upstream gradient (held fixed).
template <class T>
void AddPoseGradient(const Positions<T>& current, const std::vector<int>& particle_type, const FeatureSpec& spec,
                     const CupMotion& motion, const MatrixRows<T>& d_node, const Positions<T>* d_carried,
                     CupMotionGradient* d_motion) {
  const Eigen::Index n = current.rows();
  const Cup cup(spec.cup);
  GRAIN_CHECK(d_motion->past.size() == motion.past.size());
  if (spec.cup_distance) {
    const int column = 3 * spec.C + 7 + (spec.control_inputs ? 3 : 0);
    AddPoseDifferences(
        motion, motion.past.size(),
        [&](const CupMotion& m) {
          const PosedCup now = cup.At(m.now), then = cup.At(m.next);
          double total = 0;
          for (Eigen::Index i = 0; i < n; ++i) {
            if (particle_type[i] != 0) continue;
            const auto g =
                d_node.row(i).template segment<FeatureSpec::kCupWidth>(column).transpose().template cast<double>();
            total +=
                g.dot(CupFeaturesAtDouble(cup, now, then, current.row(i).template cast<double>().transpose(), spec));
          }
          return total;
        },
        d_motion);
  }
  if (spec.cup_frame) {
    // Phi = sum_i w_i (-sum_k q_ik . u_ik + d_carried_i . a_i), q the velocity features' gradient / std.
    const Eigen::Array3d inverse_std = spec.vel_std.array().inverse();
    AddPoseDifferences(
        motion, motion.past.size() - spec.C,
        [&](const CupMotion& m) {
          const CupCarry carry = CupCarryAt(cup, m, current, particle_type, spec.C, spec.CupRange());
          double total = 0;
          for (Eigen::Index i = 0; i < n; ++i) {
            if (carry.weight[i] == 0) continue;
            double sum = 0;
            for (int k = 1; k <= spec.C; ++k) {
              const Eigen::Vector3d q =
                  (d_node.row(i).template segment<3>(3 * (k - 1)).transpose().template cast<double>().array() *
                   inverse_std)
                      .matrix();
              sum -= q.dot(carry.velocity[k - 1].row(i).transpose());
            }
            if (d_carried && d_carried->rows() == n)
              sum += d_carried->row(i).template cast<double>().dot(carry.acceleration.row(i));
            total += carry.weight[i] * sum;
          }
          return total;
        },
        d_motion);
  }
}

template <class T>
T InverseBoundaryRange(const FeatureSpec& spec) {
  return static_cast<T>(1.0 / (spec.boundary_range > 0 ? spec.boundary_range : spec.radius));
}

}  // namespace

template <class T>
FeaturesOf<T> BuildFeatures(const std::vector<Positions<T>>& history, const Positions<T>& next,
                            const std::vector<int>& particle_type, const Graph& graph, const FeatureSpec& spec,
                            const CupMotion* cup_motion) {
  using Array3 = Eigen::Array<T, 3, 1>;
  GRAIN_CHECK(static_cast<int>(history.size()) == spec.C + 1);
  const Eigen::Index n = history.back().rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(particle_type.size()) == n && next.rows() == n);
  const Positions<T>& current = history.back();
  const Array3 mean = spec.vel_mean.cast<T>().array(), inverse_std = spec.vel_std.cast<T>().array().inverse();
  const T inverse_radius = static_cast<T>(1.0 / spec.radius);
  const T inverse_range = InverseBoundaryRange<T>(spec);
  FeaturesOf<T> features;
  features.node.resize(n, spec.NodeWidth());
  const PosedMotion posed(spec, cup_motion);
  // model.frame: cup: the glued grain's motion, weighted, taken off the sand's velocities.
  std::optional<CupCarry> carry;
  if (spec.cup_frame && posed.cup) {
    carry.emplace(CupCarryAt(*posed.cup, *cup_motion, current, particle_type, spec.C, spec.CupRange()));
    features.carried.resize(n, 3);
    for (Eigen::Index i = 0; i < n; ++i)
      features.carried.row(i) = (carry->weight[i] * carry->acceleration.row(i)).template cast<T>();
  }
  if (spec.rest_flag) features.resting.assign(static_cast<size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    int column = 0;
    for (int k = 1; k <= spec.C; ++k) {
      Array3 velocity = (history[k].row(i) - history[k - 1].row(i)).transpose().array();
      if (carry) velocity -= (carry->weight[i] * carry->velocity[k - 1].row(i)).transpose().array().template cast<T>();
      features.node.row(i).template segment<3>(column) = ((velocity - mean) * inverse_std).matrix().transpose();
      column += 3;
      if (spec.rest_flag && k == spec.C && particle_type[i] == 0) {
        features.resting[i] = static_cast<double>(velocity.matrix().norm()) < spec.rest_speed;
      }
    }
    for (int d = 0; d < 3; ++d) {
      features.node(i, column + d) =
          std::clamp((current(i, d) - static_cast<T>(spec.lower(d))) * inverse_range, T(-1), T(1));
      features.node(i, column + 3 + d) =
          std::clamp((static_cast<T>(spec.upper(d)) - current(i, d)) * inverse_range, T(-1), T(1));
    }
    column += 6;
    features.node(i, column++) = static_cast<T>(particle_type[i]);
    if (spec.control_inputs) {
      Array3 control = Array3::Zero();
      if (particle_type[i] == 1) {
        control = ((next.row(i) - current.row(i)).transpose().array() - mean) * inverse_std;
      }
      features.node.row(i).template segment<3>(column) = control.matrix().transpose();
      column += 3;
    }
    if (spec.cup_distance) {
      auto cup_columns = features.node.row(i).template segment<FeatureSpec::kCupWidth>(column);
      cup_columns.setZero();
      if (particle_type[i] == 0) {
        if (posed.cup) {
          cup_columns = CupFeaturesAtDouble(*posed.cup, posed.now, posed.then,
                                            current.row(i).template cast<double>().transpose(), spec)
                            .template cast<T>()
                            .transpose();
        } else {
          cup_columns(0) = 1;
        }
      }
      column += FeatureSpec::kCupWidth;
    }
    // The flag is piecewise constant in the positions: it has no gradient.
    if (spec.rest_flag) features.node(i, column) = static_cast<T>(features.resting[i]);
  }
  features.edge.resize(static_cast<Eigen::Index>(graph.edges()), FeatureSpec::kEdgeWidth);
  for (size_t e = 0; e < graph.edges(); ++e) {
    const Eigen::Matrix<T, 1, 3> displacement =
        (current.row(graph.senders[e]) - current.row(graph.receivers[e])) * inverse_radius;
    const auto row = static_cast<Eigen::Index>(e);
    features.edge.row(row).template head<3>() = displacement;
    features.edge(row, 3) = displacement.norm();
  }
  return features;
}

template <class T>
void BuildFeaturesBackward(const std::vector<Positions<T>>& history, const std::vector<int>& particle_type,
                           const Graph& graph, const FeatureSpec& spec, const CupMotion* cup_motion,
                           const MatrixRows<T>& d_node, const MatrixRows<T>& d_edge,
                           std::vector<Positions<T>>* d_history, Positions<T>* d_next, CupMotionGradient* d_motion,
                           const Positions<T>* d_carried) {
  using Vector3 = Eigen::Matrix<T, 3, 1>;
  const int C = spec.C;
  GRAIN_CHECK(static_cast<int>(history.size()) == C + 1 && static_cast<int>(d_history->size()) == C + 1);
  const Positions<T>& current = history.back();
  const Eigen::Index n = current.rows();
  GRAIN_CHECK(d_node.rows() == n && d_node.cols() == spec.NodeWidth() && d_next->rows() == n);
  const Vector3 inverse_std = spec.vel_std.cast<T>().array().inverse().matrix();
  const T inverse_radius = static_cast<T>(1.0 / spec.radius);
  const T inverse_range = InverseBoundaryRange<T>(spec);
  Positions<T>& d_current = (*d_history)[C];
  const PosedMotion posed(spec, cup_motion);
  std::optional<CupCarry> carry;
  if (spec.cup_frame && posed.cup) {
    carry.emplace(CupCarryAt(*posed.cup, *cup_motion, current, particle_type, C, spec.CupRange()));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    int column = 0;
    for (int k = 1; k <= C; ++k) {
      // f = (h_k - h_(k-1) - w u_k(h_C) - mean) / std.
      const Vector3 q = d_node.row(i).template segment<3>(column).transpose().cwiseProduct(inverse_std);
      (*d_history)[k].row(i) += q.transpose();
      (*d_history)[k - 1].row(i) -= q.transpose();
      if (carry && carry->weight[i] > 0) {
        const Eigen::Vector3d qd(q(0), q(1), q(2));
        const Eigen::Vector3d u = carry->velocity[k - 1].row(i).transpose();
        const Eigen::Matrix3d du = carry->jacobian[k] - carry->jacobian[k - 1];
        const Eigen::Vector3d d = carry->weight_gradient[i] * u.dot(qd) + carry->weight[i] * du.transpose() * qd;
        d_current.row(i) -= d.transpose().template cast<T>();
      }
      column += 3;
    }
    for (int d = 0; d < 3; ++d) {
      const T low = (current(i, d) - static_cast<T>(spec.lower(d))) * inverse_range;
      const T high = (static_cast<T>(spec.upper(d)) - current(i, d)) * inverse_range;
      if (low > T(-1) && low < T(1)) d_current(i, d) += d_node(i, column + d) * inverse_range;
      if (high > T(-1) && high < T(1)) d_current(i, d) -= d_node(i, column + 3 + d) * inverse_range;
    }
    column += 7;  // the boundary distances and the type
    if (spec.control_inputs) {
      if (particle_type[i] == 1) {
        const Vector3 q = d_node.row(i).template segment<3>(column).transpose().cwiseProduct(inverse_std);
        d_next->row(i) += q.transpose();
        d_current.row(i) -= q.transpose();
      }
      column += 3;
    }
    if (spec.cup_distance && particle_type[i] == 0 && posed.cup) {
      // Central differences of the cup features in the particle's position, in double.
      constexpr double kStep = 1e-7;  // m
      const Eigen::Vector3d p = current.row(i).template cast<double>().transpose();
      const Eigen::Matrix<double, FeatureSpec::kCupWidth, 1> g =
          d_node.row(i).template segment<FeatureSpec::kCupWidth>(column).transpose().template cast<double>();
      for (int d = 0; d < 3; ++d) {
        Eigen::Vector3d plus = p, minus = p;
        plus(d) += kStep, minus(d) -= kStep;
        const auto slope = (CupFeaturesAtDouble(*posed.cup, posed.now, posed.then, plus, spec) -
                            CupFeaturesAtDouble(*posed.cup, posed.now, posed.then, minus, spec)) /
                           (2 * kStep);
        d_current(i, d) += static_cast<T>(slope.dot(g));
      }
    }
    // The rest flag (spec.rest_flag, the last column) is piecewise constant: no gradient.
  }
  for (size_t e = 0; e < graph.edges(); ++e) {
    const int sender = graph.senders[e], receiver = graph.receivers[e];
    if (sender == receiver) continue;  // a self edge's features are 0 whatever the position
    const auto row = static_cast<Eigen::Index>(e);
    const Eigen::Matrix<T, 1, 3> x = (current.row(sender) - current.row(receiver)) * inverse_radius;
    const T norm = x.norm();
    Eigen::Matrix<T, 1, 3> dx = d_edge.row(row).template head<3>();
    if (norm > 0) dx += d_edge(row, 3) * x / norm;
    d_current.row(sender) += dx * inverse_radius;
    d_current.row(receiver) -= dx * inverse_radius;
  }
  if (d_motion != nullptr && posed.cup) {
    AddPoseGradient(current, particle_type, spec, *cup_motion, d_node, d_carried, d_motion);
  }
}

template FeaturesOf<float> BuildFeatures(const std::vector<Positionsf>&, const Positionsf&, const std::vector<int>&,
                                         const Graph&, const FeatureSpec&, const CupMotion*);
template FeaturesOf<double> BuildFeatures(const std::vector<Positionsd>&, const Positionsd&, const std::vector<int>&,
                                          const Graph&, const FeatureSpec&, const CupMotion*);
template void BuildFeaturesBackward(const std::vector<Positionsf>&, const std::vector<int>&, const Graph&,
                                    const FeatureSpec&, const CupMotion*, const MatrixRows<float>&,
                                    const MatrixRows<float>&, std::vector<Positionsf>*, Positionsf*, CupMotionGradient*,
                                    const Positionsf*);
template void BuildFeaturesBackward(const std::vector<Positionsd>&, const std::vector<int>&, const Graph&,
                                    const FeatureSpec&, const CupMotion*, const MatrixRows<double>&,
                                    const MatrixRows<double>&, std::vector<Positionsd>*, Positionsd*,
                                    CupMotionGradient*, const Positionsd*);

}  // namespace grain
