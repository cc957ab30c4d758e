#pragma once
// Exact optimal transport between two uniform clouds of any sizes, cost |x_i - y_j|^2.
#include <cstdint>
#include <vector>

#include "common/positions.h"

namespace grain {

// `units` of mass move from point `source` of x to point `target` of y.
struct TransportArc {
  int source = 0;     // index into x
  int target = 0;     // index into y
  int64_t units = 0;  // > 0; mass in units of 1 / lcm(n, m)
};

// Returns an optimal plan for the transportation problem with supply m/g at each of the n
// points of x, demand n/g at each of the m points of y (g = gcd(n, m)) and cost
// |x_i - y_j|^2: the uniform plan (marginals 1/n and 1/m) scaled by lcm(n, m). Integer
// marginals make the problem's vertices integer, so the plan is exact, not entropic.
// Arcs are sorted by source, then target; without ties in the costs the optimum is unique,
// a vertex, with at most n + m - 1 arcs.
//
// Method: successive shortest paths with Dijkstra on reduced costs (Edmonds & Karp, JACM
// 19, 1972; Ahuja, Magnanti & Orlin, "Network Flows", Sec. 9.7) on the dense bipartite
// graph, costs computed when needed. The dual starts from a column then row reduction and
// each point of the larger cloud first ships what it can along its reduced-cost-zero arc,
// as in Jonker & Volgenant's initialisation (Computing 38, 1987); the searches route the
// rest. A search runs over the smaller cloud's points only, each step costing O(min(n, m)),
// which is what makes a ratio of sizes cheap: on one core about 15-100 ms for 1370 x 171
// points (more when the clouds' shapes differ), under 1 ms for 125 x 16. Time grows as the
// sizes approach each other, since each path then carries little mass: about 0.2 s for
// 1000 x 900, 1.5 s for 1000 x 990 (equal sizes belong to SolveSquaredDistanceAssignment).
// Memory O(n + m + min(n, m)^2).
// Requires: x and y with n, m >= 1 rows and finite coordinates, n, m < 2^30.
std::vector<TransportArc> SolveSquaredDistanceTransport(const Positionsd& x, const Positionsd& y);

}  // namespace grain
