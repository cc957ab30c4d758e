#pragma once
// CMA-ES (Hansen & Ostermeier 2001; the defaults of Hansen's 2016 tutorial, as pycma and
// libcmaes use them, docs/reference.md, "Planning"): (mu/mu_w, lambda) recombination with active
// (negative) weights, cumulative step-size adaptation, rank-one and rank-mu updates.
//
// Bounds, when given, are handled by a transform: the search runs in an unbounded space
// and every candidate is mapped into the box by reflection at its faces (the identity
// inside the box), so every evaluated and every returned point is within bounds.
// Further constraints (the planner's rate limits) enter as a penalty added to the value,
// or by resampling; the result is the best evaluated point the caller reported feasible.
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace grain {

struct CmaesOptions {
  int population = 0;   // lambda; 0: 4 + floor(3 ln n)
  double sigma0 = 1.5;  // initial step size (in the variables' units)
  int max_iterations = 150;
  long long max_evaluations = 0;                             // 0: no budget beyond the iterations
  double target = -std::numeric_limits<double>::infinity();  // stop when best <= target
  double tol_fun = 1e-12;                                    // stop when the best values of recent iterations and the
                                                             // current population all lie within this range
  double tol_x = 1e-12;                                      // stop when sigma * every axis of C is below this
  int resample = 0;                                          // redraws of a candidate `acceptable` rejects (0: none)
  uint64_t seed = 1;
  Eigen::VectorXd lower, upper;  // box (both empty: none); lower < upper per coordinate
};

// One step of a search: a CMA-ES population, and in the planners also a Ceres iteration or
// one NLopt evaluation (planning/planner.h records them the same way).
struct SearchRecord {
  int iteration = 0;
  double best = 0;            // best value of this population (Ceres, NLopt: of this step)
  double median = 0;          // median value of this population
  double best_so_far = 0;     // best feasible value so far
  double sigma = 0;           // CMA-ES only
  double condition = 0;       // CMA-ES only: condition number of C (max / min eigenvalue)
  long long evaluations = 0;  // in all, so far (the planners: rollouts, the start included)
  double seconds = 0;         // since the start
  long long gradients = 0;    // the planners: gradients so far
  double equivalents = 0;     // the planners: rollout-equivalents so far (what the budget counts)
};

struct CmaesResult {
  Eigen::VectorXd x;      // the best feasible point evaluated (within the bounds)
  double value = 0;       // its value (without penalty)
  bool feasible = false;  // false when no evaluated point was feasible
  long long evaluations = 0;
  int iterations = 0;
  std::string stop;  // "iterations", "evaluations", "target", "tol_fun", "tol_x"
  std::vector<SearchRecord> history;
};

// One evaluated candidate: its value, a penalty the search adds (constraint violation
// times a weight) and whether it counts as a solution.
struct Evaluation {
  double value = 0;
  double penalty = 0;
  bool feasible = true;
};

// Evaluates a whole population (so that it can be spread over cores); writes one
// Evaluation per point.
using PopulationObjective = std::function<void(const std::vector<Eigen::VectorXd>&, std::vector<Evaluation>*)>;

// The search itself, ask and tell (CmaesMinimize drives it; the benchmark times it).
class Cmaes {
 public:
  Cmaes(const Eigen::VectorXd& x0, const CmaesOptions& options);
  // Draws the next population: the search-space points and their images in the box.
  void Ask(const std::function<bool(const Eigen::VectorXd&)>& acceptable = {});
  const std::vector<Eigen::VectorXd>& candidates() const { return x_; }  // in the box
  // Updates the distribution from the (penalised) values of the asked population.
  void Tell(const std::vector<double>& values);
  double sigma() const { return sigma_; }
  double condition() const;
  int lambda() const { return lambda_; }
  // sigma * the largest axis of C, and of the evolution path (tol_x).
  double StepScale() const;
  const Eigen::VectorXd& mean() const { return mean_; }

 private:
  int n_, lambda_, mu_;
  Eigen::VectorXd weights_;  // [lambda], positive for the mu best, negative after
  double mu_eff_, c_sigma_, d_sigma_, c_c_, c_1_, c_mu_, chi_n_;
  Eigen::VectorXd mean_, p_sigma_, p_c_, eigenvalues_;
  Eigen::MatrixXd C_, B_;  // C = B diag(eigenvalues) B^T
  double sigma_;
  long long generation_ = 0;
  Eigen::VectorXd lower_, upper_;
  int resample_;
  std::vector<Eigen::VectorXd> y_, x_;  // search-space samples (unbounded) and box images
  std::mt19937_64 generator_;
  std::normal_distribution<double> normal_;
};

// Minimises from x0 (mapped into the bounds). `acceptable` (may be empty) screens
// candidates before evaluation when options.resample > 0.
// Requires: options valid (population >= 2 when given, sigma0 > 0, bounds consistent).
CmaesResult CmaesMinimize(const PopulationObjective& objective, const Eigen::VectorXd& x0, const CmaesOptions& options,
                          const std::function<bool(const Eigen::VectorXd&)>& acceptable = {});

// The reflection of y into [lower, upper] per coordinate (identity inside).
Eigen::VectorXd ReflectIntoBox(const Eigen::VectorXd& y, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

}  // namespace grain
