#pragma once
// Exact Wasserstein-2 distance between two clouds of equal size and uniform weights: the
// optimal matching (paper Sec. III-C, Eq. (7)).
#include <vector>

#include "common/positions.h"

namespace grain {

struct ExactW2Result {
  double w2 = 0;            // m; sqrt(w2_squared)
  double w2_squared = 0;    // m^2; mean squared distance of the optimal matching
  double cost_sum = 0;      // m^2; sum of squared distances of the optimal matching
  std::vector<int> match;   // [N] the point of y matched to each point of x
};

// Requires: x and y non-empty, of equal size, with finite coordinates. Throws UserError
// otherwise; for clouds of different sizes it suggests the Sinkhorn divergence.
ExactW2Result ExactW2(const Positionsd& x, const Positionsd& y);

}  // namespace grain
