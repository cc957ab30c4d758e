#include "metrics/wasserstein.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "common/error.h"
#include "metrics/assignment.h"
#include "metrics/sinkhorn.h"
#include "metrics/transport.h"
#include "metrics/validation.h"

namespace grain {
namespace {

ExactW2Result EqualSizeW2(const Positionsd& x, const Positionsd& y) {
  const int n = static_cast<int>(x.rows());
  // Warm prices, used only for far-apart clouds: the entropic dual potential on y at a blur
  // of 1/50 of the clouds' diameter (scaled from GeomLoss's cost |x-y|^2/2 to |x-y|^2).
  const WarmPrices warm_prices = [&x, &y]() {
    SinkhornOptions options;
    options.debias = false;
    options.blur = std::max(BoundingDiameter(x, y) / 50, 1e-12);
    const Eigen::VectorXd potential = 2 * SinkhornDivergence(x, y, options).g_ab;
    return std::vector<double>(potential.data(), potential.data() + potential.size());
  };
  ExactW2Result result;
  result.match = SolveSquaredDistanceAssignment(x, y, warm_prices);
  for (int i = 0; i < n; ++i) result.cost_sum += (x.row(i) - y.row(result.match[i])).squaredNorm();
  result.w2_squared = result.cost_sum / n;
  result.w2 = std::sqrt(result.w2_squared);
  result.plan.reserve(n);
  for (int i = 0; i < n; ++i) result.plan.push_back({i, result.match[i], 1.0 / n});
  return result;
}

ExactW2Result DifferentSizeW2(const Positionsd& x, const Positionsd& y) {
  const std::vector<TransportArc> arcs = SolveSquaredDistanceTransport(x, y);
  const int64_t n = x.rows(), m = y.rows();
  const double replicas = static_cast<double>(n / std::gcd(n, m) * m);  // lcm(n, m)
  ExactW2Result result;
  result.plan.reserve(arcs.size());
  for (const TransportArc& arc : arcs) {
    result.cost_sum += static_cast<double>(arc.units) * (x.row(arc.source) - y.row(arc.target)).squaredNorm();
    result.plan.push_back({arc.source, arc.target, static_cast<double>(arc.units) / replicas});
  }
  result.w2_squared = result.cost_sum / replicas;
  result.w2 = std::sqrt(result.w2_squared);
  return result;
}

}  // namespace

ExactW2Result ExactW2(const Positionsd& x, const Positionsd& y) {
  if (x.rows() == 0 || y.rows() == 0) throw UserError("exact W2: a cloud is empty");
  RequireCloud("exact W2", "x", x);
  RequireCloud("exact W2", "y", y);
  if (std::max(x.rows(), y.rows()) > std::numeric_limits<int>::max() / 2) {
    throw UserError("exact W2: too many points (" + std::to_string(x.rows()) + " and " + std::to_string(y.rows()) +
                    ")");
  }
  return x.rows() == y.rows() ? EqualSizeW2(x, y) : DifferentSizeW2(x, y);
}

}  // namespace grain
