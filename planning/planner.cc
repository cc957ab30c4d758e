#include "planning/planner.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include <ceres/ceres.h>
#include <ceres/dynamic_numeric_diff_cost_function.h>
#include <nlopt.hpp>

#include "common/error.h"
#include "metrics/softmin.h"

namespace grain {
namespace {

double Since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Algorithms whose NLopt implementation takes inequality constraints.
bool TakesConstraints(const std::string& name) {
  return name == "LN_COBYLA" || name == "GN_ISRES" || name == "GN_ORIG_DIRECT" || name == "GN_ORIG_DIRECT_L";
}

}  // namespace

std::vector<std::string> NloptAlgorithms() {
  std::vector<std::string> names;
  for (int a = 0; a < NLOPT_NUM_ALGORITHMS; ++a) {
    const char* name = nlopt_algorithm_to_string(static_cast<nlopt_algorithm>(a));
    if (name == nullptr) continue;
    const std::string text = name;
    // Derivative-free (xN_) and usable alone (not the AUGLAG/MLSL wrappers that need a
    // local optimiser).
    // Also not: LN_NEWUOA (ignores bounds; LN_NEWUOA_BOUND is offered), GN_AGS (at most 10
    // dimensions; a plan has 12).
    if (text.size() > 3 && text[1] == 'N' && text[2] == '_' && text.find("AUGLAG") == std::string::npos &&
        text.find("MLSL") == std::string::npos && text != "LN_NEWUOA" && text != "GN_AGS") {
      names.push_back(text);
    }
  }
  return names;
}

PlannerMethod PlannerMethodFromString(const std::string& method, std::string* algorithm) {
  // nlopt names its algorithm; the others are their names alone.
  PlannerMethod named = PlannerMethod::kCmaes;
  if (EnumFromString(method, &named) && named != PlannerMethod::kNlopt) return named;
  if (method.rfind("nlopt:", 0) == 0) {
    const std::string name = method.substr(6);
    const std::vector<std::string> valid = NloptAlgorithms();
    if (std::find(valid.begin(), valid.end(), name) == valid.end()) {
      std::string list;
      for (const std::string& v : valid) list += (list.empty() ? "" : ", ") + v;
      throw UserError("method nlopt:" + name + " is not a derivative-free NLopt algorithm; valid: " + list);
    }
    if (algorithm) *algorithm = name;
    return PlannerMethod::kNlopt;
  }
  throw UserError("method must be cmaes, ceres, nlopt:<ALGORITHM>, lbfgs, adam or cmaes+lbfgs (got '" + method + "')");
}

bool UsesGradients(PlannerMethod method) {
  return method == PlannerMethod::kLbfgs || method == PlannerMethod::kAdam || method == PlannerMethod::kCmaesLbfgs;
}

PlannerReads ReadsOf(const std::string& name) {
  PlannerMethod method = PlannerMethod::kCmaes;
  try {
    method = PlannerMethodFromString(name);
  } catch (const UserError&) {
    return {};  // IsValid names the method
  }
  PlannerReads reads;
  reads.gradient_cost = UsesGradients(method);
  reads.step = method == PlannerMethod::kAdam;
  reads.cmaes_share = method == PlannerMethod::kCmaesLbfgs;
  reads.start_spread = method == PlannerMethod::kLbfgs || method == PlannerMethod::kAdam;
  return reads;
}

bool PlannerConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  try {
    PlannerMethodFromString(method);
  } catch (const UserError& e) {
    if (why) *why = e.what();
    return false;
  }
  if (method == "cmaes" && budget < population + 1) {
    if (why)
      *why = "budget " + std::to_string(budget) + " is less than the start and one CMA-ES population (" +
             std::to_string(population + 1) + " rollouts)";
    return false;
  }
  const PlannerMethod named = PlannerMethodFromString(method);
  // The start, one gradient, the repaired end, and a multi-start's own start (seeds > 1).
  const bool multi_start =
      (named == PlannerMethod::kLbfgs || named == PlannerMethod::kAdam) && seed > 1 && start_spread > 0;
  const double least = 2 + gradient_cost + (multi_start ? 1 : 0);
  if (UsesGradients(named) && named != PlannerMethod::kCmaesLbfgs && static_cast<double>(budget) < least) {
    if (why)
      *why = "budget " + std::to_string(budget) + " is less than the start, one gradient (gradient_cost " +
             FormatNumber(gradient_cost) + ") and the end's rollout" + (multi_start ? " and this seed's start" : "") +
             " (" + FormatNumber(least) + " rollouts)";
    return false;
  }
  const double cmaes_budget = std::floor(cmaes_share * static_cast<double>(budget));
  if (named == PlannerMethod::kCmaesLbfgs &&
      (cmaes_budget < population + 1 || static_cast<double>(budget) - cmaes_budget < gradient_cost + 1)) {
    if (why)
      *why = "budget " + std::to_string(budget) + " with cmaes_share " + FormatNumber(cmaes_share) +
             " leaves CMA-ES less than one population and the start (" + std::to_string(population + 1) +
             " rollouts) or L-BFGS less than one gradient and the end's rollout (" + FormatNumber(gradient_cost + 1) +
             ")";
    return false;
  }
  return true;
}

namespace {

// The Ceres planner's residuals (issue 5): for each final sand particle sqrt(alpha / N)
// (x_i - T_i), T_i its barycentric target under the entropic transport plan of
// S_eps(sand, target) (from the Sinkhorn potentials at eps = blur^p, recomputed at every
// evaluation, held fixed for the Jacobian's differences); sqrt(2 beta) x the dense poses'
// second differences; sqrt(2 rate_penalty) x each knot step's excess over its rate limit.
// Half the squared norm is then about J (S_eps ~ OT_eps ~ sum |x_i - T_i|^2 / 2N for p = 2).
class TransportResiduals : public ceres::CostFunction {
 public:
  // `limit`: rollouts it may use in all (counted in *rollouts); past it an evaluation fails
  // before rolling out, so Ceres shrinks its step and the iteration callback stops it.
  TransportResiduals(const PlanningProblem& problem, int sand, long long* rollouts, long long limit)
      : problem_(problem), sand_(sand), rollouts_(rollouts), limit_(limit) {
    const PlanningConfig& c = problem.config();
    set_num_residuals(3 * sand + 2 * (c.horizon - 1) + 2 * c.via_points);
    mutable_parameter_block_sizes()->push_back(problem.dimension());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = problem_.dimension();
    const bool jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    if (*rollouts_ + 1 + (jacobian ? n : 0) > limit_) return false;
    const Eigen::VectorXd z = Eigen::Map<const Eigen::VectorXd>(parameters[0], n);
    const Positionsd sand = problem_.dynamics().FinalSand(problem_.Dense(z));
    ++*rollouts_;
    if (sand.rows() != sand_ || !sand.allFinite()) return false;  // the rollout failed: Ceres shortens the step
    const Positionsd targets = BarycentricTargets(sand);
    Eigen::Map<Eigen::VectorXd> r(residuals, num_residuals());
    r = Residuals(z, sand, targets);
    if (!jacobian) return true;
    // Forward differences, the rollouts in parallel; a step away from a bound it touches.
    const Eigen::VectorXd upper = problem_.Upper();
    Eigen::MatrixXd J(num_residuals(), n);
    bool ok = true;
#pragma omp parallel for schedule(dynamic)
    for (int k = 0; k < n; ++k) {
      Eigen::VectorXd moved = z;
      const double h = moved(k) + kStep <= upper(k) ? kStep : -kStep;
      moved(k) += h;
      const Positionsd s = problem_.dynamics().FinalSand(problem_.Dense(moved));
      if (s.rows() != sand_ || !s.allFinite()) {
#pragma omp atomic write
        ok = false;
        continue;
      }
      J.col(k) = (Residuals(moved, s, targets) - r) / h;
    }
    *rollouts_ += n;
    if (!ok) return false;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(jacobians[0], num_residuals(),
                                                                                       n) = J;
    return true;
  }

 private:
  static constexpr double kStep = 1e-2;  // scaled units: 0.03 rad, 1.1 mm

  // Each sand particle's target: the barycentre of the target cloud under the entropic plan
  // of S_eps(sand, target), rows weighted b_j exp((g_j - C_ij) / eps).
  Positionsd BarycentricTargets(const Positionsd& sand) const {
    const SinkhornOptions& options = problem_.config().sinkhorn;
    const Positionsd& target = problem_.target();
    const SinkhornResult result = SinkhornDivergence(sand, target, options);
    const double epsilon = std::pow(options.blur, options.p);
    const Eigen::VectorXd h = (result.g_ab.array() / epsilon - std::log(static_cast<double>(target.rows()))).matrix();
    Eigen::VectorXd softmin(sand.rows());
    Positionsd out;
    Softmin(options.p, epsilon, sand, ColumnPoints(target), h, &softmin, {.barycenter = &out});
    return out;
  }

  Eigen::VectorXd Residuals(const Eigen::VectorXd& z, const Positionsd& sand, const Positionsd& targets) const {
    const PlanningConfig& c = problem_.config();
    Eigen::VectorXd r(num_residuals());
    const double scale = std::sqrt(c.alpha / sand_);
    Eigen::Index row = 0;
    for (Eigen::Index i = 0; i < sand.rows(); ++i) {
      for (int d = 0; d < 3; ++d) r(row++) = scale * (sand(i, d) - targets(i, d));
    }
    const double smooth = std::sqrt(2 * c.beta);
    for (const CupPose& d : PlanningProblem::SecondDifferences(problem_.Dense(z))) {
      r(row++) = smooth * d.rotation;
      r(row++) = smooth * d.translation;
    }
    const double rate = std::sqrt(2 * c.rate_penalty);
    const std::array<double, 2> limits = problem_.ScaledRateLimits();
    for (int channel = 0; channel < 2; ++channel) {
      double previous = 0;
      for (int k = 0; k < c.via_points; ++k) {
        const double value = z(channel * c.via_points + k);
        r(row++) = rate * std::max(0.0, std::abs(value - previous) - limits[channel]);
        previous = value;
      }
    }
    return r;
  }

  const PlanningProblem& problem_;
  int sand_;
  long long* rollouts_;
  long long limit_;
};

class RecordIterations : public ceres::IterationCallback {
 public:
  RecordIterations(PlanResult* result, std::chrono::steady_clock::time_point start, long long budget, int dimension)
      : result_(result), start_(start), budget_(budget), dimension_(dimension) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    SearchRecord record;
    record.iteration = summary.iteration;
    record.best = record.median = 2 * summary.cost;  // ~J
    record.best_so_far = result_->cost.J;
    record.evaluations = result_->rollouts;
    record.seconds = Since(start_);
    result_->history.push_back(record);
    // The next iteration (a step, a Jacobian of n rollouts) and the final feasible rollout
    // would pass the budget.
    return result_->rollouts + dimension_ + 2 > budget_ ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }

 private:
  PlanResult* result_;
  std::chrono::steady_clock::time_point start_;
  long long budget_;
  int dimension_;
};

// What every planner works on: the problem within its bounds, the feasible start, the
// rollout budget, and the best feasible plan seen so far (the result).
struct Search {
  const PlanningProblem& problem;
  const PlannerConfig& config;
  std::chrono::steady_clock::time_point start;
  Eigen::VectorXd lower, upper;
  Eigen::VectorXd start_z;  // the start, made feasible (the first rollout)
  double start_J = 0;
  PlanResult result;

  // What the budget has counted so far: rollouts, and gradients at their cost.
  double Spent() const {
    return static_cast<double>(result.rollouts) + config.gradient_cost * static_cast<double>(result.gradients);
  }
  // One record of the history at the spent budget.
  void Record(int iteration, double best, double median) {
    SearchRecord record;
    record.iteration = iteration;
    record.best = best;
    record.median = median;
    record.best_so_far = result.cost.J;
    record.evaluations = result.rollouts;
    record.gradients = result.gradients;
    record.equivalents = Spent();
    record.seconds = Since(start);
    result.history.push_back(record);
  }

  // Keeps `z` when it is feasible and better than the best so far.
  void Consider(const Eigen::VectorXd& z, const PlanCost& cost) {
    if (cost.ok && problem.MeetsRateLimits(z) && (z.array() >= lower.array()).all() &&
        (z.array() <= upper.array()).all() && cost.J < result.cost.J) {
      result.z = z;
      result.cost = cost;
      result.feasible = true;
    }
  }
};

// CMA-ES (paper Sec. III-C, Alg. 1): populations rolled out in parallel; the rate limits
// repaired (the nearest feasible plan rolled out, the distance penalised), penalised or
// resampled as the problem says.
// `budget`: the rollouts it may have in all, the start's included.
void PlanWithCmaes(Search& s, long long budget) {
  const PlanningConfig& pc = s.problem.config();
  CmaesOptions options;
  options.population = s.config.population;
  options.sigma0 = s.config.sigma0;
  options.max_iterations = s.config.iterations;
  options.max_evaluations = budget - 1;
  options.tol_fun = s.config.tolerance;
  options.tol_x = 1e-12;
  options.seed = s.config.seed;
  options.lower = s.lower;
  options.upper = s.upper;
  options.resample = pc.rate_limits == RateLimitMode::kResample ? 20 : 0;
  std::vector<PlanCost> costs;
  std::vector<Eigen::VectorXd> rolled;
  const bool repair = pc.rate_limits == RateLimitMode::kRepair;
  const PopulationObjective objective = [&](const std::vector<Eigen::VectorXd>& zs, std::vector<Evaluation>* out) {
    costs.assign(zs.size(), PlanCost{});
    rolled.assign(zs.begin(), zs.end());
    if (repair) {
      for (auto& z : rolled) z = s.problem.RepairRateLimits(z);
    }
#pragma omp parallel for schedule(dynamic)
    for (size_t k = 0; k < zs.size(); ++k) costs[k] = s.problem.Evaluate(rolled[k]);
    for (size_t k = 0; k < zs.size(); ++k) {
      const double violation = repair ? (zs[k] - rolled[k]).squaredNorm() : s.problem.RateViolation(zs[k]);
      (*out)[k] = {costs[k].J, pc.rate_penalty * violation, (repair || violation == 0) && costs[k].ok};
      s.Consider(rolled[k], costs[k]);
    }
  };
  const CmaesResult cmaes = CmaesMinimize(objective, s.start_z, options,
                                          [&](const Eigen::VectorXd& z) { return s.problem.MeetsRateLimits(z); });
  s.result.rollouts += cmaes.evaluations;
  s.result.stop = cmaes.stop;
  for (SearchRecord record : cmaes.history) {
    record.best_so_far = std::min(record.best_so_far, s.start_J);
    record.evaluations += 1;  // the start
    record.equivalents = static_cast<double>(record.evaluations);
    s.result.history.push_back(record);
  }
}

void PlanWithCmaes(Search& s) { PlanWithCmaes(s, s.config.budget); }

// Ceres (issue 5): Levenberg-Marquardt on the transport residuals, Jacobians by forward
// differences; the result projected onto the rate limits the penalty nearly meets. (The
// residuals' analytic Jacobian, d(final sand)/dz, would take one adjoint sweep per residual,
// 3 x the sand's count of them, where forward differences take one rollout per component of z.)
void PlanWithCeres(Search& s) {
  const long long budget = s.config.budget;
  const int n = s.problem.dimension();
  if (budget < n + 3) {
    throw UserError("budget " + std::to_string(budget) + ": the Ceres planner needs at least " + std::to_string(n + 3) +
                    " rollouts (the start, one Jacobian, the result)");
  }
  Eigen::VectorXd z = s.start_z;
  const int sand = static_cast<int>(s.problem.target().rows());
  ceres::Problem ceres_problem;
  ceres_problem.AddResidualBlock(new TransportResiduals(s.problem, sand, &s.result.rollouts, budget - 1), nullptr,
                                 z.data());
  for (int i = 0; i < n; ++i) {
    ceres_problem.SetParameterLowerBound(z.data(), i, s.lower(i));
    ceres_problem.SetParameterUpperBound(z.data(), i, s.upper(i));
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = static_cast<int>(std::max<long long>(0, (budget - 2) / (n + 1)));
  options.num_threads = 1;
  RecordIterations callback(&s.result, s.start, budget, n);
  options.callbacks.push_back(&callback);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &ceres_problem, &summary);
  s.result.stop = ceres::TerminationTypeToString(summary.termination_type);
  const Eigen::VectorXd feasible = s.problem.RepairRateLimits(z);
  s.Consider(feasible, s.problem.Evaluate(feasible));
  ++s.result.rollouts;
}

// One rate limit of NLopt's constrained algorithms: |z_index - z_previous| - limit <= 0.
struct RateConstraint {
  int index, previous;  // previous = -1: the start pose (0)
  double limit;
};

// NLopt's objective: rolls out the plan asked for (repaired or penalised unless the
// algorithm takes the rate limits as constraints) and records the evaluation.
double NloptObjective(const std::vector<double>& x, std::vector<double>&, void* data) {
  auto& s = *static_cast<Search*>(data);
  const bool constrained = TakesConstraints(s.config.method.substr(6));
  const Eigen::VectorXd asked = Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
  const bool repair = !constrained && s.problem.config().rate_limits == RateLimitMode::kRepair;
  const Eigen::VectorXd z = repair ? s.problem.RepairRateLimits(asked) : asked;
  const PlanCost cost = s.problem.Evaluate(z);
  s.Consider(z, cost);
  ++s.result.rollouts;
  const double rate = s.problem.config().rate_penalty;
  const double penalty = constrained ? 0.0
                         : repair    ? rate * (asked - z).squaredNorm()
                                     : rate * s.problem.RateViolation(z);
  const double value = cost.ok ? cost.J + penalty : std::numeric_limits<double>::max();
  SearchRecord record;
  record.iteration = static_cast<int>(s.result.rollouts - 1);
  record.best = record.median = value;
  record.best_so_far = s.result.cost.J;
  record.evaluations = s.result.rollouts;
  record.seconds = Since(s.start);
  s.result.history.push_back(record);
  return value;
}

// Any derivative-free NLopt algorithm within the bounds; the rate limits as inequality
// constraints where the algorithm takes them.
void PlanWithNlopt(Search& s) {
  const PlanningConfig& pc = s.problem.config();
  const std::string name = s.config.method.substr(6);
  nlopt::opt opt(static_cast<nlopt::algorithm>(nlopt_algorithm_from_string(name.c_str())),
                 static_cast<unsigned>(s.problem.dimension()));
  opt.set_lower_bounds(std::vector<double>(s.lower.data(), s.lower.data() + s.lower.size()));
  opt.set_upper_bounds(std::vector<double>(s.upper.data(), s.upper.data() + s.upper.size()));
  opt.set_maxeval(static_cast<int>(std::max<long long>(1, s.config.budget - 1)));
  opt.set_population(static_cast<unsigned>(s.config.population));
  nlopt::srand(s.config.seed);
  opt.set_min_objective(NloptObjective, &s);
  std::vector<RateConstraint> limits;  // outlives opt.optimize below
  if (TakesConstraints(name)) {
    const int q = pc.via_points;
    const std::array<double, 2> limit = s.problem.ScaledRateLimits();
    for (int channel = 0; channel < 2; ++channel) {
      for (int k = 0; k < q; ++k)
        limits.push_back({channel * q + k, k == 0 ? -1 : channel * q + k - 1, limit[channel]});
    }
    for (RateConstraint& l : limits) {
      opt.add_inequality_constraint(
          [](const std::vector<double>& x, std::vector<double>&, void* data) {
            const auto* l = static_cast<const RateConstraint*>(data);
            return std::abs(x[l->index] - (l->previous < 0 ? 0.0 : x[l->previous])) - l->limit;
          },
          &l, 0.0);
    }
  }
  std::vector<double> x(s.start_z.data(), s.start_z.data() + s.start_z.size());
  double value = 0;
  try {
    const nlopt::result r = opt.optimize(x, value);
    s.result.stop =
        r == nlopt::MAXEVAL_REACHED ? "evaluations" : "converged (" + std::to_string(static_cast<int>(r)) + ")";
  } catch (const nlopt::roundoff_limited&) {
    s.result.stop = "roundoff limited";  // NLopt's own stop: the best so far stands
  } catch (const std::invalid_argument& e) {
    throw UserError("nlopt:" + name + " cannot run this problem (" + e.what() + ")");
  } catch (const std::exception& e) {
    s.result.stop = "nlopt failed";
    s.result.error = "nlopt:" + name + " failed: " + e.what();
  }
}

// The gradient planners' objective (issue 36; docs/reference.md, "Planning by gradients"):
// J plus the rate limits' penalty (rate_penalty x RateViolation, the penalty mode whatever the
// problem's mode: repair has no gradient), and its gradient through the adjoint; one call is
// one gradient. The best feasible point is kept (Consider); `*best` keeps the best penalised
// one, which the planner repairs at the end.
struct GradientObjective {
  Search& s;
  Eigen::VectorXd best;
  double best_value = std::numeric_limits<double>::infinity();

  double operator()(const Eigen::VectorXd& z, Eigen::VectorXd* gradient) {
    const PlanCost cost = s.problem.EvaluateWithGradient(z, gradient);
    ++s.result.gradients;
    s.Consider(z, cost);
    double value = std::numeric_limits<double>::infinity();
    if (cost.ok) {
      const double rate = s.problem.config().rate_penalty;
      value = cost.J + rate * s.problem.RateViolation(z);
      *gradient += rate * s.problem.RateViolationGradient(z);
      if (value < best_value) best_value = value, best = z;
    }
    s.Record(static_cast<int>(s.result.gradients), value, value);
    return value;
  }
  // Gradients the rest of the budget affords, one rollout kept for the repaired end.
  long long Affordable() const {
    return static_cast<long long>(
        std::floor((static_cast<double>(s.config.budget) - 1 - s.Spent()) / s.config.gradient_cost));
  }
  // The best penalised point, repaired onto the rate limits and rolled out, when it is not
  // already feasible (one rollout).
  void Finish() {
    if (best.size() == 0 || s.problem.MeetsRateLimits(best)) return;
    const Eigen::VectorXd feasible = s.problem.RepairRateLimits(best);
    s.Consider(feasible, s.problem.Evaluate(feasible));
    ++s.result.rollouts;
    s.Record(static_cast<int>(s.result.gradients), s.result.cost.J, s.result.cost.J);
  }
};

// Bounded L-BFGS on the penalised J from `from` (NLopt LD_LBFGS), within the budget.
void LbfgsFrom(Search& s, const Eigen::VectorXd& from) {
  GradientObjective objective{s, {}};
  const long long gradients = objective.Affordable();
  s.result.stop = "budget";
  if (gradients < 1) return;
  nlopt::opt opt(nlopt::LD_LBFGS, static_cast<unsigned>(s.problem.dimension()));
  opt.set_lower_bounds(std::vector<double>(s.lower.data(), s.lower.data() + s.lower.size()));
  opt.set_upper_bounds(std::vector<double>(s.upper.data(), s.upper.data() + s.upper.size()));
  opt.set_maxeval(static_cast<int>(gradients));
  opt.set_ftol_rel(s.config.tolerance > 0 ? s.config.tolerance : 0);
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>& grad, void* data) {
        auto* o = static_cast<GradientObjective*>(data);
        if (o->Affordable() < 1) throw nlopt::forced_stop();  // NLopt's maxeval may pass by one
        const Eigen::VectorXd z = Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
        Eigen::VectorXd gradient = Eigen::VectorXd::Zero(z.size());
        const double value = (*o)(z, &gradient);
        if (!grad.empty()) Eigen::Map<Eigen::VectorXd>(grad.data(), z.size()) = gradient;
        // A failed rollout: a value L-BFGS's line search backs off from.
        return std::isfinite(value) ? value : std::numeric_limits<double>::max();
      },
      &objective);
  std::vector<double> x(from.data(), from.data() + from.size());
  double value = 0;
  try {
    const nlopt::result r = opt.optimize(x, value);
    s.result.stop = r == nlopt::MAXEVAL_REACHED ? "budget" : "converged (" + std::to_string(static_cast<int>(r)) + ")";
  } catch (const nlopt::roundoff_limited&) {
    s.result.stop = "roundoff limited";
  } catch (const nlopt::forced_stop&) {
    s.result.stop = "budget";
  } catch (const std::exception& e) {
    // NLopt reports the budget's forced stop as a generic failure; anything else stops it
    // early, the best so far standing.
    s.result.stop = objective.Affordable() < 1 ? "budget" : std::string("lbfgs stopped: ") + e.what();
  }
  objective.Finish();
}

// The start of a deterministic planner: z0 for seed 1; for seed s > 1 z0 moved by
// N(0, start_spread^2) per component, within the bounds, repaired, rolled out (one rollout),
// kept when better.
Eigen::VectorXd MultiStart(Search& s) {
  if (s.config.seed <= 1 || s.config.start_spread == 0) return s.start_z;
  std::mt19937_64 generator(s.config.seed);
  std::normal_distribution<double> normal(0, s.config.start_spread);
  Eigen::VectorXd z = s.start_z;
  for (Eigen::Index i = 0; i < z.size(); ++i) z(i) += normal(generator);
  z = s.problem.RepairRateLimits(z.cwiseMax(s.lower).cwiseMin(s.upper));
  s.Consider(z, s.problem.Evaluate(z));
  ++s.result.rollouts;
  return z;
}

void PlanWithLbfgs(Search& s) { LbfgsFrom(s, MultiStart(s)); }

// CMA-ES for cmaes_share of the budget, then L-BFGS from its best.
void PlanWithCmaesThenLbfgs(Search& s) {
  PlanWithCmaes(s, static_cast<long long>(std::floor(s.config.cmaes_share * static_cast<double>(s.config.budget))));
  const std::string cmaes_stop = s.result.stop;
  LbfgsFrom(s, s.result.feasible ? s.result.z : s.start_z);
  s.result.stop = "cmaes: " + cmaes_stop + "; lbfgs: " + s.result.stop;
}

// Adam (Kingma and Ba 2015) on the penalised J, projected onto the bounds after each step;
// a failed rollout halves the step and returns to the best point.
void PlanWithAdam(Search& s) {
  GradientObjective objective{s, {}};
  const Eigen::Index n = s.start_z.size();
  Eigen::VectorXd z = MultiStart(s), m = Eigen::VectorXd::Zero(n), v = Eigen::VectorXd::Zero(n);
  constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEpsilon = 1e-8;
  double step = s.config.step;
  int t = 0;
  s.result.stop = "budget";
  while (objective.Affordable() >= 1) {
    Eigen::VectorXd gradient = Eigen::VectorXd::Zero(n);
    if (!std::isfinite(objective(z, &gradient))) {
      // Back to the best point with half the step and fresh moments.
      step /= 2;
      if (objective.best.size() == 0) {
        s.result.stop = "the start's rollout or gradient failed";
        break;
      }
      z = objective.best;
      m.setZero(), v.setZero(), t = 0;
      continue;
    }
    ++t;
    m = kBeta1 * m + (1 - kBeta1) * gradient;
    v = kBeta2 * v + (1 - kBeta2) * gradient.cwiseProduct(gradient);
    const Eigen::VectorXd m_hat = m / (1 - std::pow(kBeta1, t)), v_hat = v / (1 - std::pow(kBeta2, t));
    z = (z.array() - step * m_hat.array() / (v_hat.array().sqrt() + kEpsilon)).matrix();
    z = z.cwiseMax(s.lower).cwiseMin(s.upper);
  }
  objective.Finish();
}

using Planner = void (*)(Search&);

// The planner of a method (the factory every method goes through).
Planner PlannerFor(PlannerMethod method) {
  switch (method) {
    case PlannerMethod::kCmaes:
      return PlanWithCmaes;
    case PlannerMethod::kCeres:
      return PlanWithCeres;
    case PlannerMethod::kNlopt:
      return PlanWithNlopt;
    case PlannerMethod::kLbfgs:
      return PlanWithLbfgs;
    case PlannerMethod::kAdam:
      return PlanWithAdam;
    case PlannerMethod::kCmaesLbfgs:
      return PlanWithCmaesThenLbfgs;
  }
  GRAIN_CHECK(false);
  return nullptr;
}

}  // namespace

void RequireDynamicsFor(const PlannerConfig& config, const PlanningProblem& problem) {
  if (UsesGradients(PlannerMethodFromString(config.method)) && !problem.HasGradient()) {
    throw UserError("planner " + config.method + " plans by gradients; the " + problem.dynamics().Name() +
                    " dynamics has none (plan through the GNS, or with cmaes, ceres or nlopt:<ALGORITHM>)");
  }
}

PlanResult Plan(const PlanningProblem& problem, const Eigen::VectorXd& z0, const PlannerConfig& config,
                const PlanCost* start_cost) {
  std::string why;
  GRAIN_CHECK(config.IsValid(&why));
  Search s{problem, config, std::chrono::steady_clock::now(), problem.Lower(), problem.Upper(), {}, 0, {}};
  s.result.cost.J = std::numeric_limits<double>::infinity();
  const PlannerMethod method = PlannerMethodFromString(config.method);
  RequireDynamicsFor(config, problem);
  // The start, made feasible: a plan is always returned, and never worse than it.
  s.start_z = problem.RepairRateLimits(z0);
  s.Consider(s.start_z, start_cost ? *start_cost : problem.Evaluate(s.start_z));
  s.result.rollouts = 1;
  s.start_J = s.result.cost.J;
  PlannerFor(method)(s);
  s.result.seconds = Since(s.start);
  s.result.rollout_equivalents = s.Spent();
  return s.result;
}

namespace {

struct ViaPointFit {
  const PlanningProblem* problem;
  const std::vector<CupPose>* dense;
  bool operator()(double const* const* parameters, double* residuals) const {
    const double* z = parameters[0];
    const int n = problem->dimension();
    const std::vector<CupPose> poses = problem->Dense(Eigen::Map<const Eigen::VectorXd>(z, n));
    const PlanningConfig& c = problem->config();
    for (size_t t = 0; t < poses.size(); ++t) {
      residuals[2 * t] = (poses[t].rotation - (*dense)[t].rotation) / c.rotation_scale;
      residuals[2 * t + 1] = (poses[t].translation - (*dense)[t].translation) / c.translation_scale;
    }
    return true;
  }
};

}  // namespace

Eigen::VectorXd FitViaPoints(const PlanningProblem& problem, const std::vector<CupPose>& dense,
                             const Eigen::VectorXd* start) {
  const int H = problem.config().horizon, q = problem.config().via_points, n = problem.dimension();
  GRAIN_CHECK(static_cast<int>(dense.size()) >= H + 1);
  // Start from the dense trajectory's poses at the knots.
  std::vector<CupPose> knots(q);
  for (int k = 0; k < q; ++k) knots[k] = dense[(k + 1) * (H / q)];
  Eigen::VectorXd z = ReflectIntoBox(start ? *start : problem.FromViaPoints(knots), problem.Lower(), problem.Upper());
  ceres::Problem fit;
  auto* cost =
      new ceres::DynamicNumericDiffCostFunction<ViaPointFit, ceres::CENTRAL>(new ViaPointFit{&problem, &dense});
  cost->AddParameterBlock(n);
  cost->SetNumResiduals(2 * (H + 1));
  fit.AddResidualBlock(cost, nullptr, z.data());
  const Eigen::VectorXd lower = problem.Lower(), upper = problem.Upper();
  for (int i = 0; i < n; ++i) {
    fit.SetParameterLowerBound(z.data(), i, lower(i));
    fit.SetParameterUpperBound(z.data(), i, upper(i));
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.function_tolerance = 1e-16;
  options.parameter_tolerance = 1e-14;
  options.gradient_tolerance = 1e-16;
  options.max_num_iterations = 200;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &fit, &summary);
  return z;
}

}  // namespace grain
