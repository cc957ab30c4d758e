#include "metrics/wasserstein.h"

#include <cmath>
#include <limits>

#include "common/error.h"
#include "metrics/assignment.h"

namespace grain {

ExactW2Result ExactW2(const Positionsd& x, const Positionsd& y) {
  if (x.rows() == 0 || y.rows() == 0) throw UserError("exact W2: a cloud is empty");
  if (x.rows() != y.rows()) {
    throw UserError("exact W2 needs two clouds of equal size (got " + std::to_string(x.rows()) +
                    " and " + std::to_string(y.rows()) +
                    " points); for clouds of different sizes use the Sinkhorn divergence "
                    "(grain metric sinkhorn)");
  }
  if (!x.allFinite() || !y.allFinite()) {
    throw UserError("exact W2: a cloud has NaN or infinite coordinates");
  }
  if (x.rows() > std::numeric_limits<int>::max() / 2) {
    throw UserError("exact W2: too many points (" + std::to_string(x.rows()) + ")");
  }
  const int n = static_cast<int>(x.rows());
  std::vector<double> cost(static_cast<size_t>(n) * n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double* row = cost.data() + static_cast<size_t>(i) * n;
    const double x0 = x(i, 0), x1 = x(i, 1), x2 = x(i, 2);
    for (int j = 0; j < n; ++j) {
      const double d0 = x0 - y(j, 0), d1 = x1 - y(j, 1), d2 = x2 - y(j, 2);
      row[j] = d0 * d0 + d1 * d1 + d2 * d2;
    }
  }
  ExactW2Result result;
  result.match = SolveAssignment(cost.data(), n);
  for (int i = 0; i < n; ++i) result.cost_sum += (x.row(i) - y.row(result.match[i])).squaredNorm();
  result.w2_squared = result.cost_sum / n;
  result.w2 = std::sqrt(result.w2_squared);
  return result;
}

}  // namespace grain
