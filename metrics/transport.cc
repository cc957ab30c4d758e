#include "metrics/transport.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "common/error.h"

namespace grain {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr int kBlock = 32;  // columns per block of the labels' running minima

// Successive shortest paths on the residual graph of the transportation problem: rows
// (supply) -> columns (demand) are uncapacitated arcs of cost c_ij; a column -> row arc
// exists where the row ships to the column. With duals u (rows) and v (columns) the reduced
// cost of a row -> column arc is c_ij - u_i - v_j. Invariant throughout: every reduced cost
// is >= 0 and every arc that carries flow has reduced cost 0, so the flow so far is optimal
// for the mass it has moved (reduced cost optimality, Ahuja, Magnanti & Orlin, Sec. 9.3)
// and Dijkstra applies.
class TransportSolver {
 public:
  using Shipments = std::vector<std::pair<int, int64_t>>;  // (row, units > 0) into a column

  TransportSolver(const Positionsd& rows, const Positionsd& columns, int64_t supply, int64_t demand)
      : rows_(rows),
        column0_(columns.col(0)),
        column1_(columns.col(1)),
        column2_(columns.col(2)),
        row_count_(static_cast<int>(rows.rows())),
        column_count_(static_cast<int>(columns.rows())),
        excess_(row_count_, supply),
        deficit_(column_count_, demand),
        u_(row_count_),
        v_(column_count_),
        shipments_(column_count_),
        label_(column_count_),
        candidates_(column_count_),
        blocks_((column_count_ + kBlock - 1) / kBlock),
        block_minimum_(blocks_),
        predecessor_(column_count_),
        row_search_(row_count_, -1),
        reach_(static_cast<size_t>(column_count_) * column_count_),
        reach_shift_(column_count_),
        reach_current_(column_count_, false) {}

  // Returns, for each column, the rows shipping to it and how much.
  const std::vector<Shipments>& Solve() {
    Initialise();
    for (int row = 0; row < row_count_; ++row) {
      while (excess_[row] > 0) Augment(row);
    }
    return shipments_;
  }

 private:
  // values_j = c_row,j + offset.
  void Costs(int row, double offset, double* values) const {
    const double x0 = rows_(row, 0), x1 = rows_(row, 1), x2 = rows_(row, 2);
    const double *y0 = column0_.data(), *y1 = column1_.data(), *y2 = column2_.data();
#pragma omp simd
    for (int j = 0; j < column_count_; ++j) {
      const double d0 = x0 - y0[j], d1 = x1 - y1[j], d2 = x2 - y2[j];
      values[j] = d0 * d0 + d1 * d1 + d2 * d2 + offset;
    }
  }

  // Column reduction, then row reduction (Jonker & Volgenant's start, for a transportation
  // problem): v_j = min_i c_ij, u_i = min_j (c_ij - v_j). Each row then ships what it can
  // along its cheapest arc, which has reduced cost 0.
  void Initialise() {
    std::fill(v_.begin(), v_.end(), kInfinity);
    for (int row = 0; row < row_count_; ++row) {
      Costs(row, 0.0, candidates_.data());
      for (int j = 0; j < column_count_; ++j) v_[j] = std::min(v_[j], candidates_[j]);
    }
    for (int row = 0; row < row_count_; ++row) {
      Costs(row, 0.0, candidates_.data());
      for (int j = 0; j < column_count_; ++j) candidates_[j] -= v_[j];
      const auto cheapest = std::min_element(candidates_.begin(), candidates_.end());
      const int column = static_cast<int>(cheapest - candidates_.begin());
      u_[row] = *cheapest;
      const int64_t amount = std::min(excess_[row], deficit_[column]);
      if (amount > 0) Ship(row, column, amount);
    }
  }

  // Adds `amount` (< 0 to take back) to what `row` ships to `column`. A change of the
  // column's shippers makes its reach stale.
  void Ship(int row, int column, int64_t amount) {
    auto& list = shipments_[column];
    auto it = std::find_if(list.begin(), list.end(), [row](const auto& s) { return s.first == row; });
    if (it == list.end()) {
      GRAIN_CHECK(amount > 0);
      list.emplace_back(row, amount);
      reach_current_[column] = false;
    } else {
      it->second += amount;
      GRAIN_CHECK(it->second >= 0);
      if (it->second == 0) list.erase(it), reach_current_[column] = false;
    }
    excess_[row] -= amount;
    deficit_[column] -= amount;
  }

  int64_t Shipped(int row, int column) const {
    for (const auto& [r, units] : shipments_[column]) {
      if (r == row) return units;
    }
    return 0;
  }

  // values_j = min over the shipping rows i of c_ij - u_i.
  void LeastOver(const Shipments& shipments, double* values) {
    std::fill(values, values + column_count_, kInfinity);
    for (const auto& [row, units] : shipments) {
      Costs(row, -u_[row], candidates_.data());
      for (int j = 0; j < column_count_; ++j) values[j] = std::min(values[j], candidates_[j]);
    }
  }

  // The shipping row minimising c_row,target - u_row.
  int Cheapest(const Shipments& shipments, int target) const {
    int best_row = -1;
    double best = kInfinity;
    for (const auto& [row, units] : shipments) {
      const double d0 = rows_(row, 0) - column0_[target], d1 = rows_(row, 1) - column1_[target],
                   d2 = rows_(row, 2) - column2_[target];
      const double value = d0 * d0 + d1 * d1 + d2 * d2 - u_[row];
      if (value < best) best = value, best_row = row;
    }
    GRAIN_CHECK(best_row >= 0);
    return best_row;
  }

  // reach_[column * n + j] + reach_shift_[column] = min over the rows i shipping to `column`
  // of c_ij - u_i: what it costs to go on from `column` through any of them (before v_j).
  // The rows of a settled column all move their dual with it, so a dual update only adds
  // to reach_shift_; the minima change only when the shippers do.
  const double* Reach(int column) {
    double* reach = reach_.data() + static_cast<size_t>(column) * column_count_;
    if (!reach_current_[column]) {
      LeastOver(shipments_[column], reach);
      reach_shift_[column] = 0;
      reach_current_[column] = true;
    }
    return reach;
  }

  // label_j = min(label_j, cost_j - v_j + offset), through `from` where shorter, block by
  // block with the blocks' minima; vectorised. A settled column's label is NaN, which no
  // comparison selects. Returns the least label.
  double Relax(const double* cost, double offset, int from) {
    double* label = label_.data();
    int* predecessor = predecessor_.data();
    const double* v = v_.data();
    double least = kInfinity;
    for (int block = 0; block < blocks_; ++block) {
      const int end = std::min(column_count_, (block + 1) * kBlock);
      double block_least = kInfinity;
#pragma omp simd reduction(min : block_least)
      for (int j = block * kBlock; j < end; ++j) {
        const double candidate = cost[j] - v[j] + offset;
        const bool shorter = candidate < label[j];
        label[j] = shorter ? candidate : label[j];
        predecessor[j] = shorter ? from : predecessor[j];
        block_least = label[j] < block_least ? label[j] : block_least;
      }
      block_minimum_[block] = block_least;
      least = std::min(least, block_least);
    }
    return least;
  }

  // The first column whose label is `least`, the least label.
  int FirstColumnAt(double least) const {
    int block = 0;
    while (!(block_minimum_[block] == least)) ++block;
    int column = block * kBlock;
    while (!(label_[column] == least)) ++column;
    return column;
  }

  // One Dijkstra search from `start` to the nearest column still short of its demand, the
  // dual update that keeps the invariant (Johnson's potentials, capped at the path length
  // as in Jonker & Volgenant), and the augmentation by the path's bottleneck. The rows a
  // settled column ships from are at its distance (their arcs back have reduced cost 0), so
  // the search runs over columns alone, going on from a column by its reach. (A search from
  // all rows with supply left at once settles more columns: the sources bring many near.)
  void Augment(int start) {
    ++search_;
    settled_columns_.clear();
    std::fill(label_.begin(), label_.end(), kInfinity);
    Costs(start, -u_[start], candidates_.data());
    double least = Relax(candidates_.data(), 0.0, -1);  // -1: from the start
    int end = -1;
    while (end < 0) {
      GRAIN_CHECK(least < kInfinity);  // a column short of demand exists while a row has excess
      const int column = FirstColumnAt(least);
      label_[column] = std::numeric_limits<double>::quiet_NaN();
      settled_columns_.push_back({column, least});
      if (deficit_[column] > 0) {
        end = column;
        break;
      }
      const double* reach = Reach(column);
      least = Relax(reach, least + reach_shift_[column], column);
    }
    const int* predecessor = predecessor_.data();
    // The path, from the end back: (row, column) forward arcs, each but the last preceded
    // by the (row, column) backward arc the row was reached by.
    path_.clear();
    for (int column = end; column >= 0; column = predecessor[column]) {
      const int from = predecessor[column];
      path_.push_back({from < 0 ? start : Cheapest(shipments_[from], column), column});
    }
    const double length = settled_columns_.back().second;
    row_search_[start] = search_;
    u_[start] += length;
    for (const auto& [column, distance] : settled_columns_) {
      v_[column] -= length - distance;
      reach_shift_[column] -= length - distance;
      for (const auto& [row, units] : shipments_[column]) {
        if (row_search_[row] != search_) row_search_[row] = search_, u_[row] += length - distance;
      }
    }
    // Bottleneck: the start's excess, the end's deficit and every backward arc's flow.
    int64_t amount = std::min(excess_[start], deficit_[end]);
    for (size_t k = 0; k + 1 < path_.size(); ++k) {
      amount = std::min(amount, Shipped(path_[k].first, predecessor[path_[k].second]));
    }
    for (const auto& [row, column] : path_) {
      Ship(row, column, amount);
      if (predecessor[column] >= 0) Ship(row, predecessor[column], -amount);
    }
  }

  const Positionsd& rows_;
  Eigen::VectorXd column0_, column1_, column2_;  // columns' coordinates, contiguous
  int row_count_, column_count_;
  std::vector<int64_t> excess_;       // [rows] supply not yet shipped
  std::vector<int64_t> deficit_;      // [columns] demand not yet received
  std::vector<double> u_, v_;         // duals of rows and columns, m^2
  std::vector<Shipments> shipments_;  // [columns]
  std::vector<double> label_;         // [columns] Dijkstra labels, NaN once settled
  std::vector<double> candidates_;    // [columns] scratch: one row's costs
  int blocks_;
  std::vector<double> block_minimum_;  // [blocks] least label in each block of kBlock columns
  std::vector<int> predecessor_;       // [columns] the column a label came through, or -1
  std::vector<int> row_search_;        // [rows] the last search that moved the row's dual
  int search_ = 0;
  std::vector<double> reach_;                            // [columns, columns] see Reach()
  std::vector<double> reach_shift_;                      // [columns]
  std::vector<bool> reach_current_;                      // [columns] false: reach_ to be recomputed
  std::vector<std::pair<int, double>> settled_columns_;  // in order, with distances
  std::vector<std::pair<int, int>> path_;                // (row, column) from the end back
};

}  // namespace

std::vector<TransportArc> SolveSquaredDistanceTransport(const Positionsd& x, const Positionsd& y) {
  GRAIN_CHECK(x.rows() >= 1 && y.rows() >= 1);
  const int64_t n = x.rows(), m = y.rows(), g = std::gcd(n, m);
  // Centred clouds have the same optimal plans: a translation changes every plan's cost by
  // the same |mean x - mean y|^2. Without the offset the first reductions meet fewer ties
  // of one extreme point (far-apart clouds), and the costs lose fewer digits.
  const Positionsd x_centred = x.rowwise() - x.colwise().mean();
  const Positionsd y_centred = y.rowwise() - y.colwise().mean();
  // Rows are the larger cloud: the searches run over the smaller one.
  const bool transposed = m > n;
  const Positionsd& rows = transposed ? y_centred : x_centred;
  const Positionsd& columns = transposed ? x_centred : y_centred;
  TransportSolver solver(rows, columns, columns.rows() / g, rows.rows() / g);
  const auto& shipments = solver.Solve();
  std::vector<TransportArc> arcs;
  for (int column = 0; column < static_cast<int>(shipments.size()); ++column) {
    for (const auto& [row, units] : shipments[column]) {
      arcs.push_back(transposed ? TransportArc{column, row, units} : TransportArc{row, column, units});
    }
  }
  std::sort(arcs.begin(), arcs.end(), [](const TransportArc& a, const TransportArc& b) {
    return a.source != b.source ? a.source < b.source : a.target < b.target;
  });
  return arcs;
}

}  // namespace grain
