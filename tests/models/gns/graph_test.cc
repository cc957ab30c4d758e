#include "models/gns/graph.h"

#include <random>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

namespace grain {
namespace {

Positionsf RandomParticles(int n, uint64_t seed, float extent = 0.05f) {
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<float> unit(0.0f, extent);
  Positionsf p(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) p(i, d) = unit(generator);
  }
  return p;
}

// All pairs, sorted per receiver by (distance, sender), capped: the definition itself.
std::vector<std::pair<int, int>> BruteForce(const Positionsf& p, const GraphOptions& options) {
  std::vector<std::pair<int, int>> edges;
  for (int r = 0; r < p.rows(); ++r) {
    std::vector<std::pair<double, int>> candidates;
    for (int s = 0; s < p.rows(); ++s) {
      if (s == r && !options.self_edges) continue;
      const double squared = (p.row(s).cast<double>() - p.row(r).cast<double>()).squaredNorm();
      if (squared < options.radius * options.radius) candidates.emplace_back(squared, s);
    }
    std::sort(candidates.begin(), candidates.end());
    if (options.max_neighbours > 0 && candidates.size() > static_cast<size_t>(options.max_neighbours)) {
      candidates.resize(options.max_neighbours);
    }
    for (const auto& [squared, s] : candidates) edges.emplace_back(s, r);
  }
  return edges;
}

TEST(GraphTest, CellListGraphEqualsAllPairsWithAndWithoutCapAndSelfEdges) {
  for (uint64_t seed = 0; seed < 5; ++seed) {
    const Positionsf p = RandomParticles(400, seed);
    for (bool self_edges : {true, false}) {
      for (int cap : {0, 1, 5, 20}) {
        GraphOptions options;
        options.self_edges = self_edges;
        options.max_neighbours = cap;
        options.radius = 0.01;
        const Graph graph = BuildRadiusGraph(p, options);
        std::vector<std::pair<int, int>> edges;
        for (size_t e = 0; e < graph.edges(); ++e) edges.emplace_back(graph.senders[e], graph.receivers[e]);
        EXPECT_EQ(edges, BruteForce(p, options)) << "seed " << seed << " self " << self_edges << " cap " << cap;
      }
    }
  }
}

TEST(GraphTest, WithoutACapTheGraphIsSymmetric) {
  const Positionsf p = RandomParticles(300, 9);
  GraphOptions options;
  const Graph graph = BuildRadiusGraph(p, options);
  std::set<std::pair<int, int>> edges;
  for (size_t e = 0; e < graph.edges(); ++e) edges.emplace(graph.senders[e], graph.receivers[e]);
  for (const auto& [s, r] : edges) EXPECT_TRUE(edges.count({r, s})) << s << "->" << r;
  EXPECT_EQ(graph.nodes, 300);
}

TEST(GraphTest, ThreeParticlesByHand) {
  Positionsf p(3, 3);
  p << 0, 0, 0, 0.01f, 0, 0, 0.03f, 0, 0;  // 0-1 within R = 0.015, 2 alone
  const Graph graph = BuildRadiusGraph(p, GraphOptions{});
  const std::vector<int> senders = {0, 1, 1, 0, 2}, receivers = {0, 0, 1, 1, 2};
  EXPECT_EQ(graph.senders, senders);
  EXPECT_EQ(graph.receivers, receivers);
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// The definition with types (issue 22): a same-type pair within radius, capped with the
// others; a sand-cup pair within rigid_radius, kept whole when rigid_uncapped.
std::vector<std::pair<int, int>> BruteForceByType(const Positionsf& p, const std::vector<int>& type,
                                                  const GraphOptions& options) {
  std::vector<std::pair<int, int>> edges;
  const double mixed = options.rigid_radius > 0 ? options.rigid_radius : options.radius;
  for (int r = 0; r < p.rows(); ++r) {
    std::vector<std::pair<double, int>> capped, kept;
    for (int s = 0; s < p.rows(); ++s) {
      if (s == r && !options.self_edges) continue;
      const double squared = (p.row(s).cast<double>() - p.row(r).cast<double>()).squaredNorm();
      if (type[s] == type[r]) {
        if (squared < options.radius * options.radius) capped.emplace_back(squared, s);
      } else if (squared < mixed * mixed) {
        (options.rigid_uncapped ? kept : capped).emplace_back(squared, s);
      }
    }
    std::sort(capped.begin(), capped.end());
    if (options.max_neighbours > 0 && capped.size() > static_cast<size_t>(options.max_neighbours)) {
      capped.resize(options.max_neighbours);
    }
    capped.insert(capped.end(), kept.begin(), kept.end());
    std::sort(capped.begin(), capped.end());
    for (const auto& [squared, s] : capped) edges.emplace_back(s, r);
  }
  return edges;
}

TEST(GraphTest, SandCupEdgesWithTheirOwnRadiusAndUncappedEqualAllPairsByType) {
  for (uint64_t seed = 0; seed < 4; ++seed) {
    const Positionsf p = RandomParticles(400, 20 + seed);
    std::vector<int> type(400);
    for (int i = 0; i < 400; ++i) type[i] = (i * 7 + static_cast<int>(seed)) % 3 == 0;
    for (double rigid_radius : {0.0, 0.006, 0.016}) {
      for (bool uncapped : {false, true}) {
        for (int cap : {0, 5}) {
          GraphOptions options;
          options.radius = 0.01;
          options.max_neighbours = cap;
          options.rigid_radius = rigid_radius;
          options.rigid_uncapped = uncapped;
          const Graph graph = BuildRadiusGraph(p, options, &type);
          std::vector<std::pair<int, int>> edges;
          for (size_t e = 0; e < graph.edges(); ++e) edges.emplace_back(graph.senders[e], graph.receivers[e]);
          EXPECT_EQ(edges, BruteForceByType(p, type, options))
              << "seed " << seed << " rigid_radius " << rigid_radius << " uncapped " << uncapped << " cap " << cap;
        }
      }
    }
  }
}

}  // namespace
}  // namespace grain
