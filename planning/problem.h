#pragma once
// The planning problem (issue 5; paper Sec. III-C, Eq. 7; docs/reference.md, "Planning"):
// Q via-points per channel (rotation about X, translation along Y) after the fixed start
// pose, knots every H / Q frames, PCHIP to every frame; cost
//   J = alpha S_eps(target, final sand) + beta sum_t |u_t - 2 u_{t-1} + u_{t-2}|^2.
// The decision vector is scaled: [theta_1 .. theta_Q] / rotation_scale, then
// [y_1 .. y_Q] / translation_scale.
#include <array>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/fields.h"
#include "common/positions.h"
#include "metrics/sinkhorn.h"
#include "planning/dynamics.h"
#include "scene/cup.h"

namespace grain {

// How a planner meets the rate limits between via-points: repair (roll out the nearest
// feasible plan, penalise the distance to it), penalty (penalise the excess), resample
// (CMA-ES draws again, then penalty).
enum class RateLimitMode { kRepair, kPenalty, kResample };
template <>
struct EnumNames<RateLimitMode> {
  static constexpr std::pair<RateLimitMode, const char*> kNames[] = {
      {RateLimitMode::kRepair, "repair"}, {RateLimitMode::kPenalty, "penalty"}, {RateLimitMode::kResample, "resample"}};
};

struct PlanningConfig {
  int via_points = 6;                                  // Q
  int horizon = 300;                                   // H frames (a multiple of Q)
  double rotation_scale = 3.141592653589793;           // rad per unit of the decision vector
  double translation_scale = 0.11;                     // m per unit
  double alpha = 1000;                                 // weight of S_eps
  double beta = 0.001;                                 // weight of the second differences
  double max_rotation = 2.8973;                        // rad, |theta| bound
  double max_translation = 0.1;                        // m, |y| bound
  double max_rotation_step = 2.1973;                   // rad between consecutive knots
  double max_translation_step = 0.02;                  // m between consecutive knots
  RateLimitMode rate_limits = RateLimitMode::kRepair;  // repair, penalty or resample (then penalty)
  double rate_penalty = 10;                            // J per squared scaled unit: repair's distance to the
                                                       // repaired point, or penalty's excess over the limits
  SinkhornOptions sinkhorn;                            // the paper's settings

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("via_points", self.via_points, "Q, via-points per channel after the start pose", Bounds::Closed(1, 100));
    v.Field("horizon", self.horizon, "H, frames of the planned trajectory (a multiple of via_points)",
            Bounds::AtLeast(2));
    v.Field("rotation_scale", self.rotation_scale, "rad per unit of the decision vector", Bounds::Positive());
    v.Field("translation_scale", self.translation_scale, "m per unit of the decision vector", Bounds::Positive());
    v.Field("alpha", self.alpha, "weight of the Sinkhorn divergence in J", Bounds::AtLeast(0));
    v.Field("beta", self.beta, "weight of the trajectory's second differences in J", Bounds::AtLeast(0));
    v.Field("max_rotation", self.max_rotation, "rad, bound on |rotation|", Bounds::Positive());
    v.Field("max_translation", self.max_translation, "m, bound on |translation|", Bounds::Positive());
    v.Field("max_rotation_step", self.max_rotation_step, "rad, rate limit between consecutive knots",
            Bounds::Positive());
    v.Field("max_translation_step", self.max_translation_step, "m, rate limit between consecutive knots",
            Bounds::Positive());
    v.Field("rate_limits", self.rate_limits,
            "repair (roll out the nearest feasible plan, penalise the distance), penalty, or resample");
    v.Field("rate_penalty", self.rate_penalty, "J per squared scaled unit of repair distance or rate excess",
            Bounds::AtLeast(0));
    v.Section("sinkhorn", self.sinkhorn, "S_eps of the cost");
  }
};

struct PlanCost {
  double J = 0;
  double sinkhorn = 0;    // S_eps(target, final sand)
  double smoothness = 0;  // sum of squared second differences of the dense poses (rad, m)
  bool ok = true;         // false when the rollout failed (J is then +inf)
  static PlanCost Failed() {
    PlanCost c;
    c.ok = false;
    c.J = c.sinkhorn = std::numeric_limits<double>::infinity();
    return c;
  }
};

class PlanningProblem {
 public:
  // Requires: config valid; target non-empty.
  PlanningProblem(const PlanningConfig& config, const Positionsd& target, const Dynamics* dynamics);

  int dimension() const { return 2 * config_.via_points; }
  // The box of the scaled decision vector.
  Eigen::VectorXd Lower() const;
  Eigen::VectorXd Upper() const;
  std::vector<CupPose> ViaPoints(const Eigen::VectorXd& z) const;
  Eigen::VectorXd FromViaPoints(const std::vector<CupPose>& via_points) const;
  // The H + 1 poses of frames 0..H.
  std::vector<CupPose> Dense(const Eigen::VectorXd& z) const;
  // sum over consecutive knots (the start pose first) of the squared excess over the rate
  // limits, in scaled units; 0 when the limits hold.
  double RateViolation(const Eigen::VectorXd& z) const;
  // The rate limits in the decision vector's units: {rotation, translation} per step
  // between consecutive via-points (the start pose first).
  std::array<double, 2> ScaledRateLimits() const;
  bool MeetsRateLimits(const Eigen::VectorXd& z) const { return RateViolation(z) == 0; }
  // Repairs z's rate limits: a feasible point near z, each knot clamped to within the rate
  // limit of the one before (the start pose first), then to the bounds (which contain the
  // start pose, so the steps stay within the limits).
  Eigen::VectorXd RepairRateLimits(const Eigen::VectorXd& z) const;
  // Second differences of the dense poses, sum of squares (rad^2 + m^2).
  static double Smoothness(const std::vector<CupPose>& poses);
  // The poses' second differences u_t - 2 u_{t-1} + u_{t-2}, t = 2..H (Eq. 8's beta term).
  static std::vector<CupPose> SecondDifferences(const std::vector<CupPose>& poses);
  // One rollout of the dynamics and the cost.
  PlanCost Evaluate(const Eigen::VectorXd& z, Positionsd* final_sand = nullptr) const;
  // Whether EvaluateWithGradient can run: the dynamics has an adjoint (the GNS).
  bool HasGradient() const { return dynamics_->HasGradient(); }
  // Evaluate's cost and, when it is ok, dJ/dz (issue 36; docs/reference.md, "Planning by
  // gradients"): alpha times the Sinkhorn divergence's envelope gradient in the final sand,
  // taken back to every frame's pose by the dynamics' adjoint, plus beta times the
  // smoothness term's, taken to z through PCHIP's Jacobian. Without the rate limits' penalty
  // (RateViolationGradient). A failed cost (not ok) also when the gradient is not finite.
  // Requires HasGradient().
  PlanCost EvaluateWithGradient(const Eigen::VectorXd& z, Eigen::VectorXd* gradient,
                                Positionsd* final_sand = nullptr) const;
  // d RateViolation / dz.
  Eigen::VectorXd RateViolationGradient(const Eigen::VectorXd& z) const;
  // d Dense(z) / dz of one channel (0 rotation in rad, 1 translation in m): [H + 1, Q].
  Eigen::MatrixXd DenseJacobian(const Eigen::VectorXd& z, int channel) const;
  // d Smoothness / d poses.
  static std::vector<CupPose> SmoothnessGradient(const std::vector<CupPose>& poses);
  // S_eps(target, sand) for any sand.
  double SinkhornTo(const Positionsd& sand) const;
  const PlanningConfig& config() const { return config_; }
  const Positionsd& target() const { return target_; }
  const Dynamics& dynamics() const { return *dynamics_; }

 private:
  PlanningConfig config_;
  Positionsd target_;
  const Dynamics* dynamics_;
};

}  // namespace grain
