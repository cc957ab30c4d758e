#include "planning/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <ceres/ceres.h>
#include <ceres/dynamic_numeric_diff_cost_function.h>
#include <nlopt.hpp>

#include "common/error.h"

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
    if (text.size() > 3 && text[1] == 'N' && text[2] == '_' && text.find("AUGLAG") == std::string::npos &&
        text.find("MLSL") == std::string::npos) {
      names.push_back(text);
    }
  }
  return names;
}

bool PlannerConfig::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  if (method == "cmaes") return true;
  if (method.rfind("nlopt:", 0) == 0) {
    const std::string name = method.substr(6);
    const std::vector<std::string> valid = NloptAlgorithms();
    if (std::find(valid.begin(), valid.end(), name) != valid.end()) return true;
    if (why) {
      std::string list;
      for (const std::string& v : valid) list += (list.empty() ? "" : ", ") + v;
      *why = "method nlopt:" + name + " is not a derivative-free NLopt algorithm; valid: " + list;
    }
    return false;
  }
  if (why) *why = "method must be cmaes or nlopt:<ALGORITHM> (got '" + method + "')";
  return false;
}

PlanResult Plan(const PlanningProblem& problem, const Eigen::VectorXd& z0, const PlannerConfig& config) {
  std::string why;
  GRAIN_CHECK(config.IsValid(&why));
  const auto start = std::chrono::steady_clock::now();
  const PlanningConfig& pc = problem.config();
  const Eigen::VectorXd lower = problem.Lower(), upper = problem.Upper();
  PlanResult result;
  result.cost.J = std::numeric_limits<double>::infinity();
  // Keeps the best feasible point seen.
  const auto consider = [&](const Eigen::VectorXd& z, const PlanCost& cost) {
    if (cost.ok && problem.MeetsRateLimits(z) && (z.array() >= lower.array()).all() &&
        (z.array() <= upper.array()).all() && cost.J < result.cost.J) {
      result.z = z;
      result.cost = cost;
      result.feasible = true;
    }
  };
  const long long budget = config.budget;
  // The start, made feasible: a plan is always returned, and never worse than it.
  const Eigen::VectorXd start_z = problem.ProjectFeasible(z0);
  consider(start_z, problem.Evaluate(start_z));
  result.rollouts = 1;

  if (config.method == "cmaes") {
    CmaesOptions options;
    options.population = config.population;
    options.sigma0 = config.sigma0;
    options.max_iterations = config.iterations;
    options.max_evaluations = budget - 1;
    options.tol_fun = 0;
    options.tol_x = 1e-12;
    options.seed = config.seed;
    options.lower = lower;
    options.upper = upper;
    options.resample = pc.rate_limits == "resample" ? 20 : 0;
    std::vector<PlanCost> costs;
    std::vector<Eigen::VectorXd> rolled;
    const bool repair = pc.rate_limits == "repair";
    const PopulationObjective objective = [&](const std::vector<Eigen::VectorXd>& zs, std::vector<Evaluation>* out) {
      costs.assign(zs.size(), PlanCost{});
      // repair: the nearest feasible plan is rolled out, the distance to it penalised.
      rolled.assign(zs.begin(), zs.end());
      if (repair) {
        for (auto& z : rolled) z = problem.ProjectFeasible(z);
      }
#pragma omp parallel for schedule(dynamic)
      for (size_t k = 0; k < zs.size(); ++k) costs[k] = problem.Evaluate(rolled[k]);
      for (size_t k = 0; k < zs.size(); ++k) {
        const double violation = repair ? (zs[k] - rolled[k]).squaredNorm() : problem.RateViolation(zs[k]);
        (*out)[k] = {costs[k].J, pc.rate_penalty * violation, (repair || violation == 0) && costs[k].ok};
        consider(rolled[k], costs[k]);
      }
    };
    const CmaesResult cmaes = CmaesMinimize(objective, start_z, options,
                                            [&](const Eigen::VectorXd& z) { return problem.MeetsRateLimits(z); });
    result.rollouts += cmaes.evaluations;
    result.stop = cmaes.stop;
    for (const CmaesIteration& it : cmaes.history) {
      result.history.push_back({it.iteration, it.best, it.median, std::min(it.best_so_far, result.cost.J), it.sigma,
                                it.condition, it.evaluations + 1, it.seconds});
    }
  } else {
    const std::string name = config.method.substr(6);
    nlopt::opt opt(static_cast<nlopt::algorithm>(nlopt_algorithm_from_string(name.c_str())),
                   static_cast<unsigned>(problem.dimension()));
    opt.set_lower_bounds(std::vector<double>(lower.data(), lower.data() + lower.size()));
    opt.set_upper_bounds(std::vector<double>(upper.data(), upper.data() + upper.size()));
    opt.set_maxeval(static_cast<int>(std::max<long long>(1, budget - 1)));
    opt.set_population(static_cast<unsigned>(config.population));
    nlopt::srand(config.seed);
    const bool constrained = TakesConstraints(name);
    struct Context {
      const PlanningProblem* problem;
      PlanResult* result;
      const std::function<void(const Eigen::VectorXd&, const PlanCost&)>* consider;
      bool constrained;
      std::chrono::steady_clock::time_point start;
    };
    const std::function<void(const Eigen::VectorXd&, const PlanCost&)> consider_fn = consider;
    Context context{&problem, &result, &consider_fn, constrained, start};
    opt.set_min_objective(
        [](const std::vector<double>& x, std::vector<double>&, void* data) {
          auto* c = static_cast<Context*>(data);
          const Eigen::VectorXd asked = Eigen::Map<const Eigen::VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
          const bool repair = !c->constrained && c->problem->config().rate_limits == "repair";
          const Eigen::VectorXd z = repair ? c->problem->ProjectFeasible(asked) : asked;
          const PlanCost cost = c->problem->Evaluate(z);
          (*c->consider)(z, cost);
          ++c->result->rollouts;
          const double rate = c->problem->config().rate_penalty;
          const double penalty = c->constrained ? 0.0
                                 : repair       ? rate * (asked - z).squaredNorm()
                                                : rate * c->problem->RateViolation(z);
          const double value = cost.ok ? cost.J + penalty : std::numeric_limits<double>::max();
          PlanRecord record;
          record.iteration = static_cast<int>(c->result->rollouts - 1);
          record.best = record.median = value;
          record.best_so_far = c->result->cost.J;
          record.rollouts = c->result->rollouts;
          record.seconds = Since(c->start);
          c->result->history.push_back(record);
          return value;
        },
        &context);
    if (constrained) {
      // One constraint per consecutive pair and channel: |z_k - z_{k-1}| - limit <= 0.
      const int q = pc.via_points;
      struct Limit {
        int index, previous;  // previous = -1: the start pose (0)
        double limit;
      };
      static thread_local std::vector<Limit> limits;
      limits.clear();
      for (int channel = 0; channel < 2; ++channel) {
        const double limit = channel == 0 ? pc.max_rotation_step / pc.rotation_scale
                                          : pc.max_translation_step / pc.translation_scale;
        for (int k = 0; k < q; ++k) limits.push_back({channel * q + k, k == 0 ? -1 : channel * q + k - 1, limit});
      }
      for (Limit& l : limits) {
        opt.add_inequality_constraint(
            [](const std::vector<double>& x, std::vector<double>&, void* data) {
              const Limit* l = static_cast<const Limit*>(data);
              return std::abs(x[l->index] - (l->previous < 0 ? 0.0 : x[l->previous])) - l->limit;
            },
            &l, 0.0);
      }
    }
    std::vector<double> x(start_z.data(), start_z.data() + start_z.size());
    double value = 0;
    try {
      const nlopt::result r = opt.optimize(x, value);
      result.stop = r == nlopt::MAXEVAL_REACHED ? "evaluations" : "converged (" + std::to_string(static_cast<int>(r)) + ")";
    } catch (const std::exception& e) {
      result.stop = std::string("nlopt stopped: ") + e.what();
    }
  }
  result.seconds = Since(start);
  return result;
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
  auto* cost = new ceres::DynamicNumericDiffCostFunction<ViaPointFit, ceres::CENTRAL>(new ViaPointFit{&problem, &dense});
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
