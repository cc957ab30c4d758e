#pragma once
// The benchmark graphs of bench/gns_bench.cc, shared with its --write_gns option.
#include <cstdint>
#include <string>

#include "models/gns/graph.h"
#include "models/gns/mlp.h"

namespace grain {

struct GnsProblem {
  Positionsf positions;                            // [N, 3] uniform in the unit cube
  Graph graph;                                     // R for 15 neighbours on average, self edges included
  MatrixRows<float> node_features, edge_features;  // standard normal, widths 25 and 4
};

GnsProblem MakeGnsProblem(int n, uint64_t seed);
// Writes gns_N<n>_{nodes,edges,senders_receivers}.npy (float64) into `dir` for N = 600, 1945.
void WriteGnsProblems(const std::string& dir);

}  // namespace grain
