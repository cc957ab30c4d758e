#include "models/gns/graph.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/error.h"

namespace grain {

Graph BuildRadiusGraph(const Positionsf& positions, const GraphOptions& options,
                       const std::vector<int>* particle_type) {
  std::string why;
  GRAIN_CHECK(options.IsValid(&why));
  const int n = static_cast<int>(positions.rows());
  Graph graph;
  graph.nodes = n;
  if (n == 0) return graph;
  GRAIN_CHECK(positions.allFinite());
  const bool by_type = particle_type != nullptr && options.ByType();
  GRAIN_CHECK(particle_type == nullptr || static_cast<int>(particle_type->size()) == n);

  // Cells of side h >= R over the bounding box: a receiver's senders lie in the 27 cells
  // around it. h = R unless that would make far more cells than particles (a cloud spread
  // far apart, as a diverging rollout's), then doubled until it does not.
  const Eigen::RowVector3d low = positions.colwise().minCoeff().cast<double>();
  const Eigen::RowVector3d high = positions.colwise().maxCoeff().cast<double>();
  const double r = by_type ? options.LongestRadius() : options.radius;
  const double most_cells = 8.0 * n + 1e6;
  double h = r;
  const auto count = [&](double side) { return ((high - low).array() / side).floor() + 1; };
  while (count(h).prod() > most_cells) h *= 2;
  const Eigen::Array3i cells = count(h).cast<int>().transpose();
  const auto cell_of = [&](int i) {
    Eigen::Array3i c;
    for (int d = 0; d < 3; ++d) {
      c(d) = std::min(cells(d) - 1, static_cast<int>((positions(i, d) - low(d)) / h));
    }
    return c;
  };
  const auto index_of = [&](const Eigen::Array3i& c) { return (c.x() * cells.y() + c.y()) * cells.z() + c.z(); };
  // Counting sort of the particles by cell.
  const size_t cell_count = static_cast<size_t>(cells.x()) * cells.y() * cells.z();
  std::vector<int> start(cell_count + 1, 0), order(n);
  std::vector<int> cell_index(n);
  for (int i = 0; i < n; ++i) ++start[(cell_index[i] = index_of(cell_of(i))) + 1];
  for (size_t c = 0; c < cell_count; ++c) start[c + 1] += start[c];
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (int i = 0; i < n; ++i) order[fill[cell_index[i]]++] = i;

  const double same2 = options.radius * options.radius;
  const double mixed = options.rigid_radius > 0 ? options.rigid_radius : options.radius;
  const double mixed2 = mixed * mixed;
  std::vector<std::pair<double, int>> candidates, uncapped;
  for (int receiver = 0; receiver < n; ++receiver) {
    candidates.clear();
    uncapped.clear();
    const Eigen::Array3i c = cell_of(receiver);
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const Eigen::Array3i neighbour = c + Eigen::Array3i(dx, dy, dz);
          if ((neighbour < 0).any() || (neighbour >= cells).any()) continue;
          const int k = index_of(neighbour);
          for (int slot = start[k]; slot < start[k + 1]; ++slot) {
            const int sender = order[slot];
            if (sender == receiver && !options.self_edges) continue;
            const double squared =
                (positions.row(sender).cast<double>() - positions.row(receiver).cast<double>()).squaredNorm();
            if (!by_type) {
              if (squared < same2) candidates.emplace_back(squared, sender);
            } else if ((*particle_type)[sender] == (*particle_type)[receiver]) {
              if (squared < same2) candidates.emplace_back(squared, sender);
            } else if (squared < mixed2) {
              (options.rigid_uncapped ? uncapped : candidates).emplace_back(squared, sender);
            }
          }
        }
      }
    }
    std::sort(candidates.begin(), candidates.end());
    const size_t keep = options.max_neighbours > 0
                            ? std::min(candidates.size(), static_cast<size_t>(options.max_neighbours))
                            : candidates.size();
    candidates.resize(keep);
    if (!uncapped.empty()) {
      candidates.insert(candidates.end(), uncapped.begin(), uncapped.end());
      std::sort(candidates.begin(), candidates.end());
    }
    for (const auto& [squared, sender] : candidates) {
      graph.senders.push_back(sender);
      graph.receivers.push_back(receiver);
    }
  }
  return graph;
}

}  // namespace grain
