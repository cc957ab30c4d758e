#include "models/gns/features.h"

#include <algorithm>
#include <optional>

#include "common/error.h"

namespace grain {

Eigen::Matrix<float, FeatureSpec::kCupWidth, 1> CupFeaturesAt(const Cup& cup, const PosedCup& now, const PosedCup& next,
                                                              const Eigen::Vector3d& point, const FeatureSpec& spec) {
  const Eigen::Vector3d local = now.ToLocal(point);
  Eigen::Vector3d normal;
  const double distance = cup.SignedDistanceAndNormalLocal(local, &normal);
  const double s = distance / spec.CupRange();
  const double w = std::clamp(1 - s, 0.0, 1.0);
  // The closest point of the solid's surface, carried by the cup over the step.
  const Eigen::Vector3d surface = local - distance * normal;
  const Eigen::Vector3d displacement = next.ToWorld(surface) - now.ToWorld(surface);
  Eigen::Matrix<float, FeatureSpec::kCupWidth, 1> out;
  out(0) = static_cast<float>(std::clamp(s, -1.0, 1.0));
  out.segment<3>(1) = (w * (now.rotation * normal)).cast<float>();
  out.segment<3>(4) = (w * displacement.array() / spec.vel_std.array()).matrix().cast<float>();
  return out;
}

Features BuildFeatures(const std::vector<Positionsf>& history, const Positionsf& next,
                       const std::vector<int>& particle_type, const Graph& graph, const FeatureSpec& spec,
                       const CupMotion* cup_motion) {
  GRAIN_CHECK(static_cast<int>(history.size()) == spec.C + 1);
  const Eigen::Index n = history.back().rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(particle_type.size()) == n && next.rows() == n);
  const Positionsf& current = history.back();
  const Eigen::Array3f mean = spec.vel_mean.cast<float>().array(),
                       inverse_std = spec.vel_std.cast<float>().array().inverse();
  const float inverse_radius = static_cast<float>(1.0 / spec.radius);
  const float inverse_range = static_cast<float>(1.0 / (spec.boundary_range > 0 ? spec.boundary_range : spec.radius));
  Features features;
  features.node.resize(n, spec.NodeWidth());
  // The cup, posed at t and t + 1, when its features are asked for and there is one.
  std::optional<Cup> cup;
  PosedCup now, then;
  if (spec.cup_distance && cup_motion != nullptr) {
    cup.emplace(spec.cup);
    now = cup->At(cup_motion->now);
    then = cup->At(cup_motion->next);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    int column = 0;
    for (int k = 1; k <= spec.C; ++k) {
      const Eigen::Array3f velocity = (history[k].row(i) - history[k - 1].row(i)).transpose().array();
      features.node.row(i).segment<3>(column) = ((velocity - mean) * inverse_std).matrix().transpose();
      column += 3;
    }
    for (int d = 0; d < 3; ++d) {
      features.node(i, column + d) =
          std::clamp((current(i, d) - static_cast<float>(spec.lower(d))) * inverse_range, -1.0f, 1.0f);
      features.node(i, column + 3 + d) =
          std::clamp((static_cast<float>(spec.upper(d)) - current(i, d)) * inverse_range, -1.0f, 1.0f);
    }
    column += 6;
    features.node(i, column++) = static_cast<float>(particle_type[i]);
    if (spec.control_inputs) {
      Eigen::Array3f control = Eigen::Array3f::Zero();
      if (particle_type[i] == 1) {
        control = ((next.row(i) - current.row(i)).transpose().array() - mean) * inverse_std;
      }
      features.node.row(i).segment<3>(column) = control.matrix().transpose();
      column += 3;
    }
    if (spec.cup_distance) {
      auto cup_columns = features.node.row(i).segment<FeatureSpec::kCupWidth>(column);
      cup_columns.setZero();
      if (particle_type[i] == 0) {
        if (cup) {
          cup_columns = CupFeaturesAt(*cup, now, then, current.row(i).cast<double>().transpose(), spec).transpose();
        } else {
          cup_columns(0) = 1;
        }
      }
    }
  }
  features.edge.resize(static_cast<Eigen::Index>(graph.edges()), FeatureSpec::kEdgeWidth);
  for (size_t e = 0; e < graph.edges(); ++e) {
    const Eigen::RowVector3f displacement =
        (current.row(graph.senders[e]) - current.row(graph.receivers[e])) * inverse_radius;
    const auto row = static_cast<Eigen::Index>(e);
    features.edge.row(row).head<3>() = displacement;
    features.edge(row, 3) = displacement.norm();
  }
  return features;
}

}  // namespace grain
