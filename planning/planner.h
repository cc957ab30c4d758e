#pragma once
// Planners of a PlanningProblem (issue 5): CMA-ES (the paper's), Ceres and any
// derivative-free NLopt algorithm, on the same rollout budget, and the via-point fit that starts them from a
// dense trajectory.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/fields.h"
#include "planning/cmaes.h"
#include "planning/problem.h"

namespace grain {

// Which of the later planners' options a method reads (all of them for a method that is not
// one, which IsValid names): the others are left out of a plan job's address and its
// summary's config, so that plans from before the gradient planners keep theirs.
struct PlannerReads {
  bool gradient_cost = true, step = true, cmaes_share = true, start_spread = true;
};
PlannerReads ReadsOf(const std::string& method);

struct PlannerConfig {
  std::string method = "cmaes";  // cmaes, ceres (Levenberg-Marquardt on transport residuals),
                                 // nlopt:<ALGORITHM> (e.g. nlopt:LN_BOBYQA), or by gradients
                                 // (issue 36): lbfgs, adam, cmaes+lbfgs
  int population = 20;           // CMA-ES lambda
  double sigma0 = 1.5;           // CMA-ES initial step, scaled units
  int iterations = 150;          // CMA-ES iterations
  long long budget = 3000;       // rollouts at most (the paper: 20 x 150)
  double tolerance = 1e-9;       // CMA-ES stops when J's recent best values and the current
                                 // population lie within this range (0: never)
  uint64_t seed = 1;
  // The gradient planners (issue 36; docs/reference.md, "Planning by gradients"):
  double gradient_cost = 3.7;  // rollouts one gradient (its rollout and the adjoint) is charged
                               // from the budget, as measured (bench/README.md, "Planning by
                               // gradients")
  double step = 0.05;          // adam: the step size, scaled units
  double cmaes_share = 0.5;    // cmaes+lbfgs: the share of the budget CMA-ES spends first
  double start_spread = 0.1;   // lbfgs, adam (deterministic from a start): seed 1 starts at z0,
                               // seed s > 1 at z0 + N(0, start_spread^2) per component (scaled
                               // units; repaired): a multi-start
  int checkpoint_every = 1;    // the adjoint's stored windows (pose_adjoint.h); the same bits

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    const PlannerReads reads = ReadsOf(self.method);
    v.Field("method", self.method, "cmaes, ceres, or nlopt:<ALGORITHM> (a derivative-free NLopt algorithm)");
    v.Field("population", self.population, "CMA-ES population lambda", Bounds::AtLeast(2));
    v.Field("sigma0", self.sigma0, "CMA-ES initial step size (scaled units)", Bounds::Positive());
    v.Field("iterations", self.iterations, "CMA-ES iterations", Bounds::AtLeast(1));
    v.Field("budget", self.budget, "rollouts at most, the start included", Bounds::AtLeast(1));
    // Also lbfgs's relative tolerance on J. (The text enters every plan's hash: unchanged.)
    v.Field("tolerance", self.tolerance, "CMA-ES: stop when J is flat to within this (0: never)", Bounds::AtLeast(0));
    v.Field("seed", self.seed, "seed of the planner", Bounds::AtLeast(0));
    v.Field("gradient_cost", self.gradient_cost,
            "lbfgs, adam, cmaes+lbfgs: rollouts one gradient is charged from the budget",
            Bounds::AtLeast(1) | Hash::OmitWhen(!reads.gradient_cost));
    v.Field("step", self.step, "adam: step size in scaled units", Bounds::Positive() | Hash::OmitWhen(!reads.step));
    v.Field("cmaes_share", self.cmaes_share, "cmaes+lbfgs: share of the budget CMA-ES spends before L-BFGS",
            Bounds::Open(0, 1) | Hash::OmitWhen(!reads.cmaes_share));
    v.Field("start_spread", self.start_spread,
            "lbfgs, adam: seeds after the first start this far (std, scaled units) from the start",
            Bounds::AtLeast(0) | Hash::OmitWhen(!reads.start_spread));
    // The adjoint's checkpoints give the same bits: never a different plan.
    v.Field("checkpoint_every", self.checkpoint_every,
            "gradient planners: steps between the adjoint's stored frames (1: every frame; the same result)",
            Bounds::AtLeast(1) | Hash::Never());
  }
};

// Derivative-free NLopt algorithms by name ("LN_BOBYQA", ...).
std::vector<std::string> NloptAlgorithms();

// The planners by family; PlannerConfig::method names one ("nlopt:<ALGORITHM>" for NLopt).
enum class PlannerMethod { kCmaes, kCeres, kNlopt, kLbfgs, kAdam, kCmaesLbfgs };
template <>
struct EnumNames<PlannerMethod> {
  static constexpr std::pair<PlannerMethod, const char*> kNames[] = {
      {PlannerMethod::kCmaes, "cmaes"}, {PlannerMethod::kCeres, "ceres"}, {PlannerMethod::kNlopt, "nlopt"},
      {PlannerMethod::kLbfgs, "lbfgs"}, {PlannerMethod::kAdam, "adam"},   {PlannerMethod::kCmaesLbfgs, "cmaes+lbfgs"}};
};
// Whether a method plans by gradients (the dynamics must have them: the GNS).
bool UsesGradients(PlannerMethod method);
// Throws UserError naming the valid methods. `algorithm` (may be null) gets the NLopt
// algorithm's name.
PlannerMethod PlannerMethodFromString(const std::string& method, std::string* algorithm = nullptr);

struct PlanResult {
  Eigen::VectorXd z;      // the best feasible decision vector
  PlanCost cost;          // its cost
  bool feasible = false;  // within the bounds and rate limits
  long long rollouts = 0;
  long long gradients = 0;         // the gradient planners' (each with its own rollout)
  double rollout_equivalents = 0;  // rollouts + gradients x gradient_cost: what the budget counts
  double seconds = 0;
  std::string stop;
  std::string error;                  // the planner could not run (an NLopt failure): the plan failed
  std::vector<SearchRecord> history;  // evaluations = rollouts, the start included
};

// Plans from z0, first projected onto the feasible set (RepairRateLimits; it counts as the
// first rollout), so the result is feasible unless every rollout failed. Populations are evaluated
// in parallel over the threads. The budget counts rollout-equivalents: a rollout 1, a gradient
// config.gradient_cost. A gradient planner on a dynamics without gradients throws UserError.
// `start_cost` (may be null): the cost of RepairRateLimits(z0), when the caller has it.
PlanResult Plan(const PlanningProblem& problem, const Eigen::VectorXd& z0, const PlannerConfig& config,
                const PlanCost* start_cost = nullptr);
// The UserError Plan throws when `config` plans by gradients and the problem's dynamics has
// none, for callers that would roll out before planning.
void RequireDynamicsFor(const PlannerConfig& config, const PlanningProblem& problem);

// The via-points whose PCHIP trajectory is closest (least squares over frames 0..H) to
// `dense` (at least H + 1 poses), within the bounds, by Ceres (Levenberg-Marquardt through
// the PCHIP decoder), from `start` (default: the dense poses at the knots). Returns the
// scaled vector.
Eigen::VectorXd FitViaPoints(const PlanningProblem& problem, const std::vector<CupPose>& dense,
                             const Eigen::VectorXd* start = nullptr);

}  // namespace grain
