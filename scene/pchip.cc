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

}  // namespace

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
    const auto upper = std::upper_bound(knots_x.begin(), knots_x.end(), x[i]);
    size_t k = static_cast<size_t>(std::max<std::ptrdiff_t>(upper - knots_x.begin() - 1, 0));
    k = std::min(k, knots_x.size() - 2);
    const double h = knots_x[k + 1] - knots_x[k];
    const double t = (x[i] - knots_x[k]) / h;
    const double t2 = t * t, t3 = t2 * t;
    // Cubic Hermite basis.
    values[i] = (2 * t3 - 3 * t2 + 1) * knots_y[k] + (t3 - 2 * t2 + t) * h * slope[k] +
                (-2 * t3 + 3 * t2) * knots_y[k + 1] + (t3 - t2) * h * slope[k + 1];
  }
  return values;
}

}  // namespace grain
