#pragma once
// Exact linear assignment on a dense square cost matrix.
#include <vector>

namespace grain {

// Returns row_to_column minimising sum_i cost[i * n + row_to_column[i]] over permutations,
// by Jonker & Volgenant's shortest augmenting path method (Computing 38, 1987): column
// reduction, reduction transfer, two passes of augmenting row reduction, then one
// Dijkstra search per row left free.
// Requires: n >= 1, cost holds n * n finite values, row-major.
std::vector<int> SolveAssignment(const double* cost, int n);

}  // namespace grain
