#include "scene/pchip.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace grain {
namespace {

int Sign(double value) { return (value > 0) - (value < 0); }

// scipy's one-sided three-point estimate at an end, kept shape-preserving.
double EndSlope(double h0, double h1, double delta0, double delta1) {
  const double slope = ((2 * h0 + h1) * delta0 - h0 * delta1) / (h0 + h1);
  if (Sign(slope) != Sign(delta0)) return 0.0;
  if (Sign(delta0) != Sign(delta1) && std::abs(slope) > std::abs(3 * delta0)) return 3 * delta0;
  return slope;
}

// EndSlope's derivatives in delta0 and delta1 (0 where it is set to 0).
Eigen::Vector2d EndSlopeGradient(double h0, double h1, double delta0, double delta1) {
  const double slope = ((2 * h0 + h1) * delta0 - h0 * delta1) / (h0 + h1);
  if (Sign(slope) != Sign(delta0)) return Eigen::Vector2d::Zero();
  if (Sign(delta0) != Sign(delta1) && std::abs(slope) > std::abs(3 * delta0)) return Eigen::Vector2d(3, 0);
  return Eigen::Vector2d((2 * h0 + h1) / (h0 + h1), -h0 / (h0 + h1));
}

// d slope_k / d knots_y: [knots, knots], as PchipSlopes computes the slopes.
Eigen::MatrixXd PchipSlopesJacobian(const std::vector<double>& knots_x, const std::vector<double>& knots_y) {
  const size_t n = knots_x.size();
  std::vector<double> h(n - 1), delta(n - 1);
  // d delta_k / d y: -1 / h_k at k, 1 / h_k at k + 1.
  for (size_t k = 0; k + 1 < n; ++k) {
    h[k] = knots_x[k + 1] - knots_x[k];
    delta[k] = (knots_y[k + 1] - knots_y[k]) / h[k];
  }
  const auto d_delta = [&](size_t k) {
    Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(static_cast<Eigen::Index>(n));
    row(static_cast<Eigen::Index>(k)) = -1 / h[k];
    row(static_cast<Eigen::Index>(k + 1)) = 1 / h[k];
    return row;
  };
  Eigen::MatrixXd jacobian = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  if (n == 2) {
    jacobian.row(0) = jacobian.row(1) = d_delta(0);
    return jacobian;
  }
  for (size_t k = 1; k + 1 < n; ++k) {
    if (Sign(delta[k - 1]) * Sign(delta[k]) <= 0) continue;
    const double w1 = 2 * h[k] + h[k - 1];
    const double w2 = h[k] + 2 * h[k - 1];
    const double denominator = w1 / delta[k - 1] + w2 / delta[k];
    const double scale = (w1 + w2) / (denominator * denominator);
    jacobian.row(static_cast<Eigen::Index>(k)) =
        scale * (w1 / (delta[k - 1] * delta[k - 1]) * d_delta(k - 1) + w2 / (delta[k] * delta[k]) * d_delta(k));
  }
  const Eigen::Vector2d first = EndSlopeGradient(h[0], h[1], delta[0], delta[1]);
  jacobian.row(0) = first(0) * d_delta(0) + first(1) * d_delta(1);
  const Eigen::Vector2d last = EndSlopeGradient(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
  jacobian.row(static_cast<Eigen::Index>(n - 1)) = last(0) * d_delta(n - 2) + last(1) * d_delta(n - 3);
  return jacobian;
}

// The interval [k, k + 1] of PchipInterpolate holding x, and x's place t in it.
size_t IntervalOf(const std::vector<double>& knots_x, double x, double* t) {
  const auto upper = std::upper_bound(knots_x.begin(), knots_x.end(), x);
  size_t k = static_cast<size_t>(std::max<std::ptrdiff_t>(upper - knots_x.begin() - 1, 0));
  k = std::min(k, knots_x.size() - 2);
  *t = (x - knots_x[k]) / (knots_x[k + 1] - knots_x[k]);
  return k;
}

}  // namespace

Eigen::MatrixXd PchipJacobian(const std::vector<double>& knots_x, const std::vector<double>& knots_y,
                              const std::vector<double>& x) {
  PchipSlopes(knots_x, knots_y);  // checks the arguments
  const Eigen::MatrixXd d_slope = PchipSlopesJacobian(knots_x, knots_y);
  const auto n = static_cast<Eigen::Index>(knots_x.size());
  Eigen::MatrixXd jacobian = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(x.size()), n);
  for (size_t i = 0; i < x.size(); ++i) {
    double t = 0;
    const size_t k = IntervalOf(knots_x, x[i], &t);
    const double h = knots_x[k + 1] - knots_x[k];
    const double t2 = t * t, t3 = t2 * t;
    const auto row = static_cast<Eigen::Index>(i);
    jacobian(row, static_cast<Eigen::Index>(k)) += 2 * t3 - 3 * t2 + 1;
    jacobian(row, static_cast<Eigen::Index>(k + 1)) += -2 * t3 + 3 * t2;
    jacobian.row(row) += (t3 - 2 * t2 + t) * h * d_slope.row(static_cast<Eigen::Index>(k)) +
                         (t3 - t2) * h * d_slope.row(static_cast<Eigen::Index>(k + 1));
  }
  return jacobian;
}

std::vector<double> PchipSlopes(const std::vector<double>& knots_x, const std::vector<double>& knots_y) {
  const size_t n = knots_x.size();
  GRAIN_CHECK(n >= 2 && knots_y.size() == n);
  std::vector<double> h(n - 1), delta(n - 1);
  for (size_t k = 0; k + 1 < n; ++k) {
    h[k] = knots_x[k + 1] - knots_x[k];
    GRAIN_CHECK(h[k] > 0);
    delta[k] = (knots_y[k + 1] - knots_y[k]) / h[k];
  }
  std::vector<double> slope(n, 0.0);
  if (n == 2) {
    slope[0] = slope[1] = delta[0];
    return slope;
  }
  for (size_t k = 1; k + 1 < n; ++k) {
    // Weighted harmonic mean of the neighbouring secants where they agree in sign.
    if (Sign(delta[k - 1]) * Sign(delta[k]) <= 0) continue;
    const double w1 = 2 * h[k] + h[k - 1];
    const double w2 = h[k] + 2 * h[k - 1];
    slope[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
  }
  slope[0] = EndSlope(h[0], h[1], delta[0], delta[1]);
  slope[n - 1] = EndSlope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
  return slope;
}

std::vector<double> PchipInterpolate(const std::vector<double>& knots_x, const std::vector<double>& knots_y,
                                     const std::vector<double>& x) {
  const std::vector<double> slope = PchipSlopes(knots_x, knots_y);
  std::vector<double> values(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    // The interval [k, k+1] holding x (the end intervals extend outwards).
    double t = 0;
    const size_t k = IntervalOf(knots_x, x[i], &t);
    const double h = knots_x[k + 1] - knots_x[k];
    const double t2 = t * t, t3 = t2 * t;
    // Cubic Hermite basis.
    values[i] = (2 * t3 - 3 * t2 + 1) * knots_y[k] + (t3 - 2 * t2 + t) * h * slope[k] +
                (-2 * t3 + 3 * t2) * knots_y[k + 1] + (t3 - t2) * h * slope[k + 1];
  }
  return values;
}

}  // namespace grain
