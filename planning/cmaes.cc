#include "planning/cmaes.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include <Eigen/Eigenvalues>

#include "common/error.h"

namespace grain {

Eigen::VectorXd ReflectIntoBox(const Eigen::VectorXd& y, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  if (lower.size() == 0) return y;
  Eigen::VectorXd x(y.size());
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    const double width = upper(i) - lower(i);
    // A triangle wave of period 2 * width: lower .. upper .. lower.
    double t = std::fmod(y(i) - lower(i), 2 * width);
    if (t < 0) t += 2 * width;
    x(i) = lower(i) + (t <= width ? t : 2 * width - t);
  }
  return x;
}

Cmaes::Cmaes(const Eigen::VectorXd& x0, const CmaesOptions& options)
    : n_(static_cast<int>(x0.size())),
      sigma_(options.sigma0),
      lower_(options.lower),
      upper_(options.upper),
      resample_(options.resample),
      generator_(options.seed) {
  GRAIN_CHECK(n_ >= 1 && options.sigma0 > 0 && lower_.size() == upper_.size());
  GRAIN_CHECK(lower_.size() == 0 || (lower_.size() == n_ && (upper_ - lower_).minCoeff() > 0));
  const double n = n_;
  lambda_ = options.population > 0 ? options.population : 4 + static_cast<int>(std::floor(3 * std::log(n)));
  GRAIN_CHECK(lambda_ >= 2);
  mu_ = lambda_ / 2;
  // Hansen (2016), "The CMA Evolution Strategy: A Tutorial", Table 1 (active weights).
  Eigen::VectorXd raw(lambda_);
  for (int i = 0; i < lambda_; ++i) raw(i) = std::log((lambda_ + 1) / 2.0) - std::log(i + 1.0);
  const Eigen::VectorXd positive = raw.head(mu_);
  mu_eff_ = positive.sum() * positive.sum() / positive.squaredNorm();
  const Eigen::VectorXd negative = raw.tail(lambda_ - mu_);
  const double mu_eff_minus =
      negative.size() > 0 && negative.squaredNorm() > 0 ? negative.sum() * negative.sum() / negative.squaredNorm() : 0;
  c_sigma_ = (mu_eff_ + 2) / (n + mu_eff_ + 5);
  d_sigma_ = 1 + c_sigma_ + 2 * std::max(0.0, std::sqrt((mu_eff_ - 1) / (n + 1)) - 1);
  c_c_ = (4 + mu_eff_ / n) / (n + 4 + 2 * mu_eff_ / n);
  c_1_ = 2 / ((n + 1.3) * (n + 1.3) + mu_eff_);
  c_mu_ = std::min(1 - c_1_, 2 * (mu_eff_ - 2 + 1 / mu_eff_) / ((n + 2) * (n + 2) + mu_eff_));
  const double alpha_mu = 1 + c_1_ / c_mu_;
  const double alpha_mu_eff = 1 + 2 * mu_eff_minus / (mu_eff_ + 2);
  const double alpha_posdef = (1 - c_1_ - c_mu_) / (n * c_mu_);
  const double negative_scale = std::min({alpha_mu, alpha_mu_eff, alpha_posdef});
  const double positive_sum = positive.sum();
  const double negative_sum = -negative.sum();
  weights_.resize(lambda_);
  for (int i = 0; i < lambda_; ++i) {
    weights_(i) = raw(i) >= 0 ? raw(i) / positive_sum : negative_scale * raw(i) / negative_sum;
  }
  chi_n_ = std::sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n));
  mean_ = lower_.size() > 0 ? ReflectIntoBox(x0, lower_, upper_) : x0;
  p_sigma_ = Eigen::VectorXd::Zero(n_);
  p_c_ = Eigen::VectorXd::Zero(n_);
  C_ = Eigen::MatrixXd::Identity(n_, n_);
  B_ = Eigen::MatrixXd::Identity(n_, n_);
  eigenvalues_ = Eigen::VectorXd::Ones(n_);
}

void Cmaes::Ask(const std::function<bool(const Eigen::VectorXd&)>& acceptable) {
  y_.resize(lambda_);
  x_.resize(lambda_);
  const Eigen::VectorXd scale = eigenvalues_.cwiseSqrt();
  Eigen::VectorXd z(n_);
  for (int k = 0; k < lambda_; ++k) {
    // Redraw a rejected candidate up to resample_ times; the last draw stands (and the
    // caller's penalty applies to it).
    for (int attempt = 0; attempt <= resample_; ++attempt) {
      for (int i = 0; i < n_; ++i) z(i) = normal_(generator_);
      y_[k] = B_ * scale.cwiseProduct(z);  // ~ N(0, C)
      x_[k] = ReflectIntoBox(mean_ + sigma_ * y_[k], lower_, upper_);
      if (!acceptable || acceptable(x_[k])) break;
    }
  }
}

void Cmaes::Tell(const std::vector<double>& values) {
  GRAIN_CHECK(static_cast<int>(values.size()) == lambda_);
  std::vector<int> order(lambda_);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return values[a] < values[b]; });
  const double n = n_;
  ++generation_;
  // Mean: the positive weights' recombination (c_m = 1).
  Eigen::VectorXd y_w = Eigen::VectorXd::Zero(n_);
  for (int i = 0; i < mu_; ++i) y_w += weights_(i) * y_[order[i]];
  mean_ += sigma_ * y_w;
  // C^(-1/2) y = B diag(1/sqrt(eigenvalues)) B^T y.
  const Eigen::VectorXd inverse_scale = eigenvalues_.cwiseSqrt().cwiseInverse();
  const auto inverse_sqrt = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
    return B_ * inverse_scale.cwiseProduct(B_.transpose() * v);
  };
  p_sigma_ = (1 - c_sigma_) * p_sigma_ + std::sqrt(c_sigma_ * (2 - c_sigma_) * mu_eff_) * inverse_sqrt(y_w);
  const double norm_sigma = p_sigma_.norm();
  const double h_sigma_bound = (1.4 + 2 / (n + 1)) * chi_n_;
  const bool h_sigma = norm_sigma / std::sqrt(1 - std::pow(1 - c_sigma_, 2.0 * generation_)) < h_sigma_bound;
  p_c_ = (1 - c_c_) * p_c_ + (h_sigma ? std::sqrt(c_c_ * (2 - c_c_) * mu_eff_) : 0.0) * y_w;
  // Rank-one and rank-mu updates with active weights (the negative ones rescaled so that
  // their vectors have the length n in the C^(-1/2) metric).
  Eigen::MatrixXd rank_mu = Eigen::MatrixXd::Zero(n_, n_);
  for (int i = 0; i < lambda_; ++i) {
    const Eigen::VectorXd& y = y_[order[i]];
    double w = weights_(i);
    if (w < 0) w *= n / std::max(inverse_sqrt(y).squaredNorm(), 1e-300);
    rank_mu.noalias() += w * y * y.transpose();
  }
  const double delta_h = h_sigma ? 0.0 : c_c_ * (2 - c_c_);
  C_ = (1 + c_1_ * delta_h - c_1_ - c_mu_ * weights_.sum()) * C_ + c_1_ * p_c_ * p_c_.transpose() + c_mu_ * rank_mu;
  sigma_ *= std::exp(std::min(1.0, (c_sigma_ / d_sigma_) * (norm_sigma / chi_n_ - 1)));
  // Eigendecomposition of the symmetrised C.
  C_ = 0.5 * (C_ + C_.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(C_);
  eigenvalues_ = solver.eigenvalues().cwiseMax(1e-300);
  B_ = solver.eigenvectors();
}

double Cmaes::condition() const { return eigenvalues_.maxCoeff() / eigenvalues_.minCoeff(); }

double Cmaes::StepScale() const {
  return sigma_ * std::max(std::sqrt(C_.diagonal().maxCoeff()), p_c_.cwiseAbs().maxCoeff());
}

CmaesResult CmaesMinimize(const PopulationObjective& objective, const Eigen::VectorXd& x0, const CmaesOptions& options,
                          const std::function<bool(const Eigen::VectorXd&)>& acceptable) {
  const auto start = std::chrono::steady_clock::now();
  Cmaes search(x0, options);
  CmaesResult result;
  result.value = std::numeric_limits<double>::infinity();
  const int lambda = search.lambda();
  // Flat-fitness history for tol_fun: the best values of the last 10 + 30 n / lambda
  // iterations (pycma's tolfun criterion).
  const size_t window = 10 + static_cast<size_t>(std::ceil(30.0 * x0.size() / lambda));
  std::vector<double> recent_best;
  std::vector<Evaluation> evaluations;
  for (int iteration = 1;; ++iteration) {
    search.Ask(options.resample > 0 ? acceptable : std::function<bool(const Eigen::VectorXd&)>{});
    const std::vector<Eigen::VectorXd>& candidates = search.candidates();
    evaluations.assign(candidates.size(), Evaluation{});
    objective(candidates, &evaluations);
    result.evaluations += lambda;
    std::vector<double> penalised(lambda);
    for (int k = 0; k < lambda; ++k) {
      const Evaluation& e = evaluations[k];
      penalised[k] = std::isfinite(e.value) ? e.value + e.penalty : std::numeric_limits<double>::max();
      if (e.feasible && std::isfinite(e.value) && e.value < result.value) {
        result.value = e.value;
        result.x = candidates[k];
        result.feasible = true;
      }
    }
    search.Tell(penalised);
    std::vector<double> sorted = penalised;
    std::sort(sorted.begin(), sorted.end());
    SearchRecord record;
    record.iteration = iteration;
    record.best = sorted.front();
    record.median = lambda % 2 ? sorted[lambda / 2] : 0.5 * (sorted[lambda / 2 - 1] + sorted[lambda / 2]);
    record.best_so_far = result.value;
    record.sigma = search.sigma();
    record.condition = search.condition();
    record.evaluations = result.evaluations;
    record.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.history.push_back(record);
    result.iterations = iteration;
    recent_best.push_back(sorted.front());
    if (recent_best.size() > window) recent_best.erase(recent_best.begin());
    if (result.feasible && result.value <= options.target) {
      result.stop = "target";
      break;
    }
    if (iteration >= options.max_iterations) {
      result.stop = "iterations";
      break;
    }
    if (options.max_evaluations > 0 && result.evaluations + lambda > options.max_evaluations) {
      result.stop = "evaluations";
      break;
    }
    if (recent_best.size() == window) {
      const auto [low, high] = std::minmax_element(recent_best.begin(), recent_best.end());
      const double range = std::max(*high, sorted.back()) - std::min(*low, sorted.front());
      if (range < options.tol_fun) {
        result.stop = "tol_fun";
        break;
      }
    }
    if (search.StepScale() < options.tol_x) {
      result.stop = "tol_x";
      break;
    }
  }
  return result;
}

}  // namespace grain
