#pragma once
// Exact Wasserstein-2 distance between two clouds with uniform weights (1/n on x, 1/m on y):
// the optimal transport plan (paper Sec. III-C, Eq. (7)); for equal sizes, the optimal
// matching.
#include <vector>

#include "common/positions.h"

namespace grain {

// Mass `mass` moves from point `x` of the first cloud to point `y` of the second.
struct TransportEntry {
  int x = 0;        // index into x
  int y = 0;        // index into y
  double mass = 0;  // > 0; the plan's entries sum to 1
};

struct ExactW2Result {
  double w2 = 0;                     // m; sqrt(w2_squared)
  double w2_squared = 0;             // m^2; sum_ij plan_ij |x_i - y_j|^2, the optimal transport cost
  double cost_sum = 0;               // m^2; lcm(n, m) * w2_squared: the sum of squared distances of
                                     // the optimal matching between the clouds replicated to
                                     // lcm(n, m) points each; for n = m, that of the matching
  std::vector<int> match;            // [n] for n = m: the point of y matched to each point of x;
                                     // empty for clouds of different sizes
  std::vector<TransportEntry> plan;  // [K] the optimal plan's nonzero entries, sorted by x then y
                                     // (for n = m, the matching with mass 1/n each)
};

// Equal sizes take the optimal assignment (metrics/assignment.h); different sizes take the
// transportation problem with integer marginals m/g and n/g, g = gcd(n, m), which is exact
// (metrics/transport.h): tens of ms for 1370 x 171 points on one core, slower as the sizes
// approach each other.
// Requires: x and y non-empty, with finite coordinates. Throws UserError otherwise.
ExactW2Result ExactW2(const Positionsd& x, const Positionsd& y);

}  // namespace grain
