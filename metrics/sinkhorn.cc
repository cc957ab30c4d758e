#include "metrics/sinkhorn.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "metrics/softmin.h"
#include "metrics/validation.h"

namespace grain {
namespace {

constexpr int kMaxEpsilonSteps = 100000;  // a schedule longer than this is a mistake

// L1 distance between the weights w and the marginal of a plan whose potential moves from
// `before` to `after` in one softmin update: that marginal is w exp((before - after)/eps).
double MarginalError(const Eigen::VectorXd& weights, const Eigen::VectorXd& before, const Eigen::VectorXd& after,
                     double eps) {
  return (weights.array() * (1.0 - ((before - after).array() / eps).exp()).abs()).sum();
}

// Sinkhorn iterations at a fixed epsilon (alternating for OT(a,b), averaged for the
// symmetric self-transport problems) until every plan's marginal error is at most
// options.marginal_tolerance, or options.max_final_iterations.
//
// OT(a,b) is over-relaxed, f <- f + omega (T(g) - f) (Thibault et al. 2021, "Overrelaxed
// Sinkhorn-Knopp algorithm for regularized optimal transport"): the first iterations are
// plain (omega = 1) and measure the linear convergence rate kappa of the marginal error;
// then omega = 2 / (1 + sqrt(1 - kappa)), the optimal relaxation of a linear iteration
// with that rate. The fixed point, hence the result, is the same; only the count changes.
void ConvergeAtFinalEpsilon(const SinkhornOptions& options, double eps, const Positionsd& x,
                            const ColumnPoints& x_columns, const Eigen::VectorXd& a, const Eigen::VectorXd& a_log,
                            const Positionsd& y, const ColumnPoints& y_columns, const Eigen::VectorXd& b,
                            const Eigen::VectorXd& b_log, Eigen::VectorXd* f_ba, Eigen::VectorXd* g_ab,
                            Eigen::VectorXd* f_aa, Eigen::VectorXd* g_bb, SinkhornResult* result) {
  const int p = options.p;
  const bool debias = options.debias;
  Eigen::VectorXd updated_f(x.rows()), updated_g(y.rows());
  bool self_converged = !debias;
  result->converged = false;
  constexpr int kPlainIterations = 4;  // iterations that measure the rate
  double omega = 1.0, previous_error = 0;
  while (result->final_iterations < options.max_final_iterations) {
    ++result->final_iterations;
    Softmin(p, eps, x, y_columns, b_log + *g_ab / eps, &updated_f);
    // With omega != 1 the relaxed f is not T(g): its side of the plan is off by this much.
    double error = MarginalError(a, *f_ba + omega * (updated_f - *f_ba), updated_f, eps);
    *f_ba += omega * (updated_f - *f_ba);
    Softmin(p, eps, y, x_columns, a_log + *f_ba / eps, &updated_g);
    error += MarginalError(b, *g_ab, updated_g, eps);
    *g_ab += omega * (updated_g - *g_ab);
    if (result->final_iterations == kPlainIterations && previous_error > 0) {
      const double kappa = error / previous_error;
      if (kappa > 0 && kappa < 1) omega = 2.0 / (1.0 + std::sqrt(1.0 - kappa));
    } else if (omega > 1 && error > previous_error) {
      omega = 1.0;  // over-relaxation made it worse: plain Sinkhorn from here on
    }
    previous_error = error;
    if (!self_converged) {
      Softmin(p, eps, x, x_columns, a_log + *f_aa / eps, &updated_f);
      Softmin(p, eps, y, y_columns, b_log + *g_bb / eps, &updated_g);
      const double self_error =
          std::max(MarginalError(a, *f_aa, updated_f, eps), MarginalError(b, *g_bb, updated_g, eps));
      *f_aa = 0.5 * (*f_aa + updated_f);
      *g_bb = 0.5 * (*g_bb + updated_g);
      // The symmetric problems converge much faster; once settled they are left alone.
      self_converged = self_error <= options.marginal_tolerance;
      error = std::max(error, self_error);
    }
    result->marginal_error = error;
    if (error <= options.marginal_tolerance && self_converged) {
      result->converged = true;
      return;
    }
  }
}

}  // namespace

double BoundingDiameter(const Positionsd& x, const Positionsd& y) {
  const Eigen::RowVector3d low = x.colwise().minCoeff().cwiseMin(y.colwise().minCoeff());
  const Eigen::RowVector3d high = x.colwise().maxCoeff().cwiseMax(y.colwise().maxCoeff());
  return (high - low).norm();
}

std::vector<double> EpsilonSchedule(int p, double diameter, double blur, double scaling) {
  std::vector<double> schedule{std::pow(diameter, p)};
  // numpy.arange(start, stop, step): ceil((stop - start) / step) values; the second is
  // start + step, the k-th start + k * ((start + step) - start).
  const double start = p * std::log(diameter);
  const double stop = p * std::log(blur);
  const double step = p * std::log(scaling);
  const double length = std::ceil((stop - start) / step);
  const double delta = (start + step) - start;
  for (int k = 0; k < length; ++k) {
    schedule.push_back(std::exp(k == 1 ? start + step : start + k * delta));
  }
  schedule.push_back(std::pow(blur, p));
  return schedule;
}

SinkhornResult SinkhornDivergence(const Positionsd& x_input, const Eigen::VectorXd& a, const Positionsd& y_input,
                                  const Eigen::VectorXd& b, const SinkhornOptions& options, bool gradient) {
  std::string why;
  if (!options.IsValid(&why)) throw UserError("Sinkhorn divergence: " + why);
  RequireCloud("Sinkhorn divergence", "x", x_input, &a);
  RequireCloud("Sinkhorn divergence", "y", y_input, &b);
  // Costs, values and gradients do not change under a common translation; centring both
  // clouds keeps the p = 2 expansion (|y|^2 / (2 eps) terms) exact far from the origin.
  const Eigen::RowVector3d center = 0.5 * (x_input.colwise().minCoeff().cwiseMin(y_input.colwise().minCoeff()) +
                                           x_input.colwise().maxCoeff().cwiseMax(y_input.colwise().maxCoeff()));
  const Positionsd x = x_input.rowwise() - center;
  const Positionsd y = y_input.rowwise() - center;
  if (std::abs(a.sum() - b.sum()) > 1e-9 * std::max(a.sum(), b.sum())) {
    throw UserError("Sinkhorn divergence: the clouds' weights sum to " + FormatNumber(a.sum()) + " and " +
                    FormatNumber(b.sum()) + "; balanced transport needs equal sums");
  }
  const int p = options.p;
  const bool debias = options.debias;

  SinkhornResult result;
  result.diameter = BoundingDiameter(x, y);
  // Clouds of one single common point have diameter 0, where GeomLoss's schedule takes
  // log(0); starting at the blur gives the same (zero) divergence without it.
  const double diameter = result.diameter > 0 ? result.diameter : options.blur;
  if (!(std::pow(options.blur, p) > 1e-280)) {
    throw UserError("Sinkhorn divergence: blur " + FormatNumber(options.blur) + " is too small (blur^p underflows)");
  }
  const double steps = std::ceil(std::log(options.blur / diameter) / std::log(options.scaling));
  if (steps > kMaxEpsilonSteps) {
    throw UserError("Sinkhorn divergence: blur " + FormatNumber(options.blur) + " with scaling " +
                    FormatNumber(options.scaling) + " takes " + FormatNumber(steps) +
                    " epsilon steps from the diameter " + FormatNumber(diameter) + "; at most " +
                    std::to_string(kMaxEpsilonSteps) + " (raise blur or lower scaling)");
  }
  result.epsilons = EpsilonSchedule(p, diameter, options.blur, options.scaling);

  const Eigen::VectorXd a_log = a.array().log().matrix();
  const Eigen::VectorXd b_log = b.array().log().matrix();
  const ColumnPoints x_columns(x);
  const ColumnPoints y_columns(y);
  const Eigen::Index n = x.rows(), m = y.rows();

  Eigen::VectorXd f_ba(n), g_ab(m), f_aa, g_bb;
  Eigen::VectorXd ft_ba(n), gt_ab(m), ft_aa, gt_bb;
  if (debias) {
    f_aa.resize(n), g_bb.resize(m), ft_aa.resize(n), gt_bb.resize(m);
  }

  // Initialisation at the coarsest temperature.
  double eps = result.epsilons.front();
  Softmin(p, eps, x, y_columns, b_log, &f_ba);
  Softmin(p, eps, y, x_columns, a_log, &g_ab);
  if (debias) {
    Softmin(p, eps, x, x_columns, a_log, &f_aa);
    Softmin(p, eps, y, y_columns, b_log, &g_bb);
  }

  // Epsilon-scaling descent with symmetric (averaged) updates, every epsilon once.
  for (double next_eps : result.epsilons) {
    eps = next_eps;
    Softmin(p, eps, x, y_columns, b_log + g_ab / eps, &ft_ba);
    Softmin(p, eps, y, x_columns, a_log + f_ba / eps, &gt_ab);
    if (debias) {
      Softmin(p, eps, x, x_columns, a_log + f_aa / eps, &ft_aa);
      Softmin(p, eps, y, y_columns, b_log + g_bb / eps, &gt_bb);
    }
    f_ba = 0.5 * (f_ba + ft_ba);
    g_ab = 0.5 * (g_ab + gt_ab);
    if (debias) {
      f_aa = 0.5 * (f_aa + ft_aa);
      g_bb = 0.5 * (g_bb + gt_bb);
    }
  }
  if (options.marginal_tolerance > 0) {
    ConvergeAtFinalEpsilon(options, eps, x, x_columns, a, a_log, y, y_columns, b, b_log, &f_ba, &g_ab, &f_aa, &g_bb,
                           &result);
  }

  // Last extrapolation at eps = blur^p: one plain simultaneous update. The gradient comes
  // from this step alone, the previous potentials held fixed (the envelope theorem).
  Positionsd grad_ab, grad_aa;
  Eigen::VectorXd row_cost;
  Softmin(p, eps, x, y_columns, b_log + g_ab / eps, &ft_ba,
          {.gradient = gradient ? &grad_ab : nullptr, .cost = &row_cost});
  result.transport_cost = a.dot(row_cost);
  Softmin(p, eps, y, x_columns, a_log + f_ba / eps, &gt_ab);
  if (debias) {
    Softmin(p, eps, x, x_columns, a_log + f_aa / eps, &ft_aa, {.gradient = gradient ? &grad_aa : nullptr});
    Softmin(p, eps, y, y_columns, b_log + g_bb / eps, &gt_bb);
  }

  if (debias) {
    result.value = a.dot(ft_ba - ft_aa) + b.dot(gt_ab - gt_bb);
  } else {
    result.value = a.dot(ft_ba) + b.dot(gt_ab);
  }
  if (gradient) {
    if (debias) grad_ab -= grad_aa;
    result.gradient = grad_ab.array().colwise() * a.array();
  }
  result.f_ba = std::move(ft_ba);
  result.g_ab = std::move(gt_ab);
  result.f_aa = std::move(ft_aa);
  result.g_bb = std::move(gt_bb);
  return result;
}

SinkhornResult SinkhornDivergence(const Positionsd& x, const Positionsd& y, const SinkhornOptions& options,
                                  bool gradient) {
  const Eigen::VectorXd a = Eigen::VectorXd::Constant(x.rows(), 1.0 / std::max<Eigen::Index>(x.rows(), 1));
  const Eigen::VectorXd b = Eigen::VectorXd::Constant(y.rows(), 1.0 / std::max<Eigen::Index>(y.rows(), 1));
  return SinkhornDivergence(x, a, y, b, options, gradient);
}

}  // namespace grain
