#include "metrics/sinkhorn.h"

#include <cmath>

#include "common/error.h"
#include "metrics/softmin.h"

namespace grain {
namespace {

void RequireCloud(const Positionsd& points, const Eigen::VectorXd& weights, const char* name) {
  const std::string cloud(name);
  if (points.rows() == 0) throw UserError("Sinkhorn divergence: cloud " + cloud + " is empty");
  if (!points.allFinite()) {
    throw UserError("Sinkhorn divergence: cloud " + cloud + " has NaN or infinite coordinates");
  }
  if (weights.size() != points.rows()) {
    throw UserError("Sinkhorn divergence: cloud " + cloud + " has " +
                    std::to_string(points.rows()) + " points but " +
                    std::to_string(weights.size()) + " weights");
  }
  if (!weights.allFinite() || (weights.array() < 0).any() || !(weights.sum() > 0)) {
    throw UserError("Sinkhorn divergence: weights of cloud " + cloud +
                    " must be finite, non-negative and not all zero");
  }
}

double BoundingDiameter(const Positionsd& x, const Positionsd& y) {
  const Eigen::RowVector3d low = x.colwise().minCoeff().cwiseMin(y.colwise().minCoeff());
  const Eigen::RowVector3d high = x.colwise().maxCoeff().cwiseMax(y.colwise().maxCoeff());
  return (high - low).norm();
}

}  // namespace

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

SinkhornResult SinkhornDivergence(const Positionsd& x, const Eigen::VectorXd& a,
                                  const Positionsd& y, const Eigen::VectorXd& b,
                                  const SinkhornOptions& options, bool gradient) {
  std::string why;
  if (!options.IsValid(&why)) throw UserError("Sinkhorn divergence: " + why);
  RequireCloud(x, a, "x");
  RequireCloud(y, b, "y");
  if (std::abs(a.sum() - b.sum()) > 1e-9 * std::max(a.sum(), b.sum())) {
    throw UserError("Sinkhorn divergence: the clouds' weights sum to " + FormatNumber(a.sum()) +
                    " and " + FormatNumber(b.sum()) + "; balanced transport needs equal sums");
  }
  const int p = options.p;
  const bool debias = options.debias;

  SinkhornResult result;
  result.diameter = BoundingDiameter(x, y);
  // Clouds of one single common point have diameter 0, where GeomLoss's schedule takes
  // log(0); starting at the blur gives the same (zero) divergence without it.
  const double diameter = std::max(result.diameter, options.blur);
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

  // Last extrapolation at eps = blur^p: one plain simultaneous update. The gradient comes
  // from this step alone, the previous potentials held fixed (the envelope theorem).
  Positionsd grad_ab, grad_aa;
  Softmin(p, eps, x, y_columns, b_log + g_ab / eps, &ft_ba, gradient ? &grad_ab : nullptr);
  Softmin(p, eps, y, x_columns, a_log + f_ba / eps, &gt_ab);
  if (debias) {
    Softmin(p, eps, x, x_columns, a_log + f_aa / eps, &ft_aa, gradient ? &grad_aa : nullptr);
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

SinkhornResult SinkhornDivergence(const Positionsd& x, const Positionsd& y,
                                  const SinkhornOptions& options, bool gradient) {
  const Eigen::VectorXd a = Eigen::VectorXd::Constant(x.rows(), 1.0 / std::max<Eigen::Index>(x.rows(), 1));
  const Eigen::VectorXd b = Eigen::VectorXd::Constant(y.rows(), 1.0 / std::max<Eigen::Index>(y.rows(), 1));
  return SinkhornDivergence(x, a, y, b, options, gradient);
}

}  // namespace grain
