#include "metrics/wasserstein.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "metrics/assignment.h"
#include "metrics/sinkhorn.h"
#include "metrics/validation.h"

namespace grain {

ExactW2Result ExactW2(const Positionsd& x, const Positionsd& y) {
  if (x.rows() == 0 || y.rows() == 0) throw UserError("exact W2: a cloud is empty");
  if (x.rows() != y.rows()) {
    throw UserError("exact W2 needs two clouds of equal size (got " + std::to_string(x.rows()) +
                    " and " + std::to_string(y.rows()) +
                    " points); for clouds of different sizes use the Sinkhorn divergence "
                    "(grain metric sinkhorn)");
  }
  RequireCloud("exact W2", "x", x);
  RequireCloud("exact W2", "y", y);
  if (x.rows() > std::numeric_limits<int>::max() / 2) {
    throw UserError("exact W2: too many points (" + std::to_string(x.rows()) + ")");
  }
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
  return result;
}

}  // namespace grain
