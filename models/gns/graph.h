#pragma once
// The GNS's graph (paper Sec. III-B): an edge from every particle within the connectivity
// radius R of a receiver to it, found with a cell list.
#include <algorithm>
#include <string>
#include <vector>

#include "common/fields.h"
#include "common/positions.h"

namespace grain {

struct GraphOptions {
  double radius = 0.015;        // m, connectivity radius R (paper Sec. IV-B)
  bool self_edges = true;       // an edge from each particle to itself (DeepMind's GNS adds them)
  int max_neighbours = 0;       // > 0: keep only this many senders per receiver, nearest first,
                                // itself included (the authors' code keeps 20); 0: all
  double rigid_radius = 0;      // m, radius of the edges between a sand and a cup particle (either
                                // way); 0: radius (issue 22)
  bool rigid_uncapped = false;  // those edges never dropped by max_neighbours, which then caps the
                                // edges between particles of one type only

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("radius", self.radius, "connectivity radius R in m", Bounds::Positive());
    v.Field("self_edges", self.self_edges, "an edge from each particle to itself");
    v.Field("max_neighbours", self.max_neighbours, "cap on senders per receiver, nearest first (0 = none)",
            Bounds::AtLeast(0));
    v.Field("rigid_radius", self.rigid_radius,
            "radius in m of the edges between a sand and a cup particle, either way (0: radius)",
            Bounds::AtLeast(0) | Hash::OmitWhen(self.rigid_radius == 0));
    v.Field("rigid_uncapped", self.rigid_uncapped,
            "edges between a sand and a cup particle are never dropped by max_neighbours (which then caps the edges "
            "between particles of one type)",
            Hash::OmitWhen(!self.rigid_uncapped));
  }
  double LongestRadius() const { return std::max(radius, rigid_radius); }
  // Whether the particle types shape the graph.
  bool ByType() const { return rigid_radius > 0 || rigid_uncapped; }
};

// Edges sender -> receiver, grouped by receiver in increasing order and, within a receiver,
// by increasing distance (ties by sender index): the same positions give the same graph.
struct Graph {
  int nodes = 0;
  std::vector<int> senders;    // [E]
  std::vector<int> receivers;  // [E]
  size_t edges() const { return senders.size(); }
};

// Every ordered pair (sender, receiver) with |p_s - p_r| < radius (and s != r unless
// self_edges), capped per receiver when max_neighbours > 0. With `particle_type` and
// options.ByType(), a pair of a sand and a cup particle is an edge within rigid_radius (when
// > 0) instead, and with rigid_uncapped such edges are all kept and the cap counts the others.
// Requires: options valid, positions finite, particle_type (when given) of one per row.
Graph BuildRadiusGraph(const Positionsf& positions, const GraphOptions& options,
                       const std::vector<int>* particle_type = nullptr);

}  // namespace grain
