#include "planning/problem.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "scene/pchip.h"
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

Eigen::VectorXd PlanningProblem::RateViolationGradient(const Eigen::VectorXd& z) const {
  const int q = config_.via_points;
  const std::array<double, 2> limits = ScaledRateLimits();
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(z.size());
  for (int channel = 0; channel < 2; ++channel) {
    for (int k = 0; k < q; ++k) {
      const int i = channel * q + k;
      const double step = z(i) - (k == 0 ? 0.0 : z(i - 1));
      const double excess = std::abs(step) - limits[channel];
      if (excess <= 1e-12) continue;
      const double d = 2 * excess * (step > 0 ? 1.0 : -1.0);
      gradient(i) += d;
      if (k > 0) gradient(i - 1) -= d;
    }
  }
  return gradient;
}

Eigen::MatrixXd PlanningProblem::DenseJacobian(const Eigen::VectorXd& z, int channel) const {
  const int q = config_.via_points, H = config_.horizon;
  GRAIN_CHECK(z.size() == 2 * q && (channel == 0 || channel == 1));
  // As ViaPointTrajectory: knots every H / Q frames, the start pose (0) first.
  std::vector<double> knots_x(q + 1), knots_y(q + 1, 0.0), at(H + 1);
  const double scale = channel == 0 ? config_.rotation_scale : config_.translation_scale;
  for (int k = 0; k <= q; ++k) knots_x[k] = static_cast<double>(k * (H / q));
  for (int k = 1; k <= q; ++k) knots_y[k] = z(channel * q + k - 1) * scale;
  for (int t = 0; t <= H; ++t) at[t] = t;
  return PchipJacobian(knots_x, knots_y, at).rightCols(q) * scale;
}

std::vector<CupPose> PlanningProblem::SmoothnessGradient(const std::vector<CupPose>& poses) {
  std::vector<CupPose> gradient(poses.size());
  const std::vector<CupPose> second = SecondDifferences(poses);
  for (size_t k = 0; k < second.size(); ++k) {
    const size_t t = k + 2;
    for (const auto& [at, weight] : {std::pair{t, 2.0}, std::pair{t - 1, -4.0}, std::pair{t - 2, 2.0}}) {
      gradient[at].rotation += weight * second[k].rotation;
      gradient[at].translation += weight * second[k].translation;
    }
  }
  return gradient;
}

PlanCost PlanningProblem::EvaluateWithGradient(const Eigen::VectorXd& z, Eigen::VectorXd* gradient,
                                               Positionsd* final_sand) const {
  GRAIN_CHECK(HasGradient() && gradient != nullptr);
  const std::vector<CupPose> poses = Dense(z);
  PlanCost cost;
  cost.smoothness = Smoothness(poses);
  std::vector<CupPose> d_poses;
  Positionsd sand;
  try {
    // The final sand's share: alpha dS_eps/dx, the envelope gradient (metrics/sinkhorn.h) of
    // the divergence from the sand to the target; its value is Evaluate's, S_eps(target, sand).
    sand = dynamics_->FinalSandAndGradient(
        poses,
        [&](const Positionsd& x) {
          if (!x.allFinite()) throw UserError("the final sand is not finite");
          cost.sinkhorn = SinkhornTo(x);
          return (config_.alpha * SinkhornDivergence(x, target_, config_.sinkhorn, true).gradient).eval();
        },
        &d_poses);
    cost.ok = sand.rows() > 0 && sand.allFinite();
  } catch (const std::exception&) {
    cost.ok = false;
  }
  if (!cost.ok) {
    if (final_sand) final_sand->resize(0, 3);
    return PlanCost::Failed();
  }
  cost.J = config_.alpha * cost.sinkhorn + config_.beta * cost.smoothness;
  const std::vector<CupPose> d_smooth = SmoothnessGradient(poses);
  Eigen::VectorXd d_rotation(poses.size()), d_translation(poses.size());
  for (size_t t = 0; t < poses.size(); ++t) {
    d_rotation(static_cast<Eigen::Index>(t)) = d_poses[t].rotation + config_.beta * d_smooth[t].rotation;
    d_translation(static_cast<Eigen::Index>(t)) = d_poses[t].translation + config_.beta * d_smooth[t].translation;
  }
  const int q = config_.via_points;
  gradient->resize(2 * q);
  gradient->head(q) = DenseJacobian(z, 0).transpose() * d_rotation;
  gradient->tail(q) = DenseJacobian(z, 1).transpose() * d_translation;
  if (!gradient->allFinite()) {  // the adjoint overflowed: no step can be taken from it
    if (final_sand) final_sand->resize(0, 3);
    return PlanCost::Failed();
  }
  if (final_sand) *final_sand = std::move(sand);
  return cost;
}

}  // namespace grain
