#include "planning/problem.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "scene/trajectory.h"

namespace grain {

bool PlanningConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  if (horizon % via_points != 0) {
    if (why)
      *why = "horizon (" + std::to_string(horizon) + ") must be a multiple of via_points (" +
             std::to_string(via_points) + ")";
    return false;
  }
  return true;
}

PlanningProblem::PlanningProblem(const PlanningConfig& config, const Positionsd& target, const Dynamics* dynamics)
    : config_(config), target_(target), dynamics_(dynamics) {
  std::string why;
  GRAIN_CHECK(config_.IsValid(&why) && target_.rows() > 0 && dynamics_ != nullptr);
}

Eigen::VectorXd PlanningProblem::Lower() const { return -Upper(); }

Eigen::VectorXd PlanningProblem::Upper() const {
  const int q = config_.via_points;
  Eigen::VectorXd upper(2 * q);
  upper.head(q).setConstant(config_.max_rotation / config_.rotation_scale);
  upper.tail(q).setConstant(config_.max_translation / config_.translation_scale);
  return upper;
}

std::vector<CupPose> PlanningProblem::ViaPoints(const Eigen::VectorXd& z) const {
  const int q = config_.via_points;
  GRAIN_CHECK(z.size() == 2 * q);
  std::vector<CupPose> via(q);
  for (int k = 0; k < q; ++k) via[k] = {z(k) * config_.rotation_scale, z(q + k) * config_.translation_scale};
  return via;
}

Eigen::VectorXd PlanningProblem::FromViaPoints(const std::vector<CupPose>& via) const {
  const int q = config_.via_points;
  GRAIN_CHECK(static_cast<int>(via.size()) == q);
  Eigen::VectorXd z(2 * q);
  for (int k = 0; k < q; ++k) {
    z(k) = via[k].rotation / config_.rotation_scale;
    z(q + k) = via[k].translation / config_.translation_scale;
  }
  return z;
}

std::vector<CupPose> PlanningProblem::Dense(const Eigen::VectorXd& z) const {
  return ViaPointTrajectory(ViaPoints(z), config_.horizon);
}

double PlanningProblem::RateViolation(const Eigen::VectorXd& z) const {
  const int q = config_.via_points;
  const std::array<double, 2> limits = ScaledRateLimits();
  double violation = 0;
  for (int channel = 0; channel < 2; ++channel) {
    double previous = 0;  // the start pose
    for (int k = 0; k < q; ++k) {
      const double value = z(channel * q + k);
      // A step at the limit, up to rounding, meets it (RepairRateLimits's clamps land there).
      const double excess = std::abs(value - previous) - limits[channel];
      if (excess > 1e-12) violation += excess * excess;
      previous = value;
    }
  }
  return violation;
}

Eigen::VectorXd PlanningProblem::RepairRateLimits(const Eigen::VectorXd& z) const {
  const int q = config_.via_points;
  const std::array<double, 2> limits = ScaledRateLimits();
  const Eigen::VectorXd upper = Upper();
  Eigen::VectorXd out = z;
  for (int channel = 0; channel < 2; ++channel) {
    double previous = 0;
    for (int k = 0; k < q; ++k) {
      const int i = channel * q + k;
      double value = std::clamp(z(i), previous - limits[channel], previous + limits[channel]);
      value = std::clamp(value, -upper(i), upper(i));
      out(i) = previous = value;
    }
  }
  return out;
}

std::array<double, 2> PlanningProblem::ScaledRateLimits() const {
  return {config_.max_rotation_step / config_.rotation_scale, config_.max_translation_step / config_.translation_scale};
}

std::vector<CupPose> PlanningProblem::SecondDifferences(const std::vector<CupPose>& poses) {
  std::vector<CupPose> out;
  for (size_t t = 2; t < poses.size(); ++t) {
    out.push_back({poses[t].rotation - 2 * poses[t - 1].rotation + poses[t - 2].rotation,
                   poses[t].translation - 2 * poses[t - 1].translation + poses[t - 2].translation});
  }
  return out;
}

double PlanningProblem::Smoothness(const std::vector<CupPose>& poses) {
  double total = 0;
  for (const CupPose& d : SecondDifferences(poses)) total += d.rotation * d.rotation + d.translation * d.translation;
  return total;
}

double PlanningProblem::SinkhornTo(const Positionsd& sand) const {
  return SinkhornDivergence(target_, sand, config_.sinkhorn).value;
}

PlanCost PlanningProblem::Evaluate(const Eigen::VectorXd& z, Positionsd* final_sand) const {
  const std::vector<CupPose> poses = Dense(z);
  PlanCost cost;
  cost.smoothness = Smoothness(poses);
  Positionsd sand;
  try {
    sand = dynamics_->FinalSand(poses);
    if (sand.rows() > 0 && sand.allFinite()) {
      cost.sinkhorn = SinkhornTo(sand);
      cost.J = config_.alpha * cost.sinkhorn + config_.beta * cost.smoothness;
    } else {
      cost.ok = false;
    }
  } catch (const std::exception&) {
    cost.ok = false;  // a numerical failure of this rollout (e.g. sand too far for Sinkhorn)
  }
  if (!cost.ok) {
    cost.J = cost.sinkhorn = std::numeric_limits<double>::infinity();
    sand.resize(0, 3);
  }
  if (final_sand) *final_sand = std::move(sand);
  return cost;
}

}  // namespace grain
