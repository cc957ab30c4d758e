#pragma once
// Exact linear assignment on a dense square cost matrix.
#include <functional>
#include <vector>

#include "common/positions.h"

namespace grain {

// Returns row_to_column minimising sum_i cost[i * n + row_to_column[i]] over permutations,
// by Jonker & Volgenant's shortest augmenting path method (Computing 38, 1987): column
// reduction, reduction transfer, two passes of augmenting row reduction, then one
// Dijkstra search per row left free.
// With `prices` (n column prices, e.g. a near-optimal dual from an entropic solver), the
// column reduction is replaced by a row reduction against them: good prices leave few rows
// for the costly augmentation. Any prices give the optimum; only the time changes.
// Requires: n >= 1, cost holds n * n finite values, row-major; prices null or n finite.
std::vector<int> SolveAssignment(const double* cost, int n, const double* prices = nullptr);

// Prices on demand, for SolveSquaredDistanceAssignment.
using WarmPrices = std::function<std::vector<double>()>;

// The same for the costs |x_i - y_j|^2, computed as needed instead of stored: memory O(n)
// and faster than a matrix that does not fit in cache. When the initial reductions leave
// more than a quarter of the rows unassigned (distributions far apart, where the searches
// would dominate), it starts again from the prices `warm_prices` returns, if given (e.g.
// entropic dual potentials).
// Requires: x and y with the same number n >= 1 of rows; warm_prices returning n finite.
std::vector<int> SolveSquaredDistanceAssignment(const Positionsd& x, const Positionsd& y,
                                                const WarmPrices& warm_prices = {});

}  // namespace grain
