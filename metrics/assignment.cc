#include "metrics/assignment.h"

#include <cmath>
#include <limits>

#include "common/error.h"

namespace grain {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

class AssignmentSolver {
 public:
  AssignmentSolver(const double* cost, int n)
      : cost_(cost), n_(n), row_to_column_(n, -1), column_to_row_(n, -1), price_(n) {}

  std::vector<int> Solve() {
    std::vector<int> free_rows = ReduceColumns();
    for (int pass = 0; pass < 2 && !free_rows.empty(); ++pass) {
      free_rows = AugmentingRowReduction(free_rows);
    }
    for (int row : free_rows) Augment(row);
    return row_to_column_;
  }

 private:
  double Cost(int row, int column) const {
    return cost_[static_cast<size_t>(row) * n_ + column];
  }

  // Column reduction and reduction transfer: prices v_j = min_i c_ij, each column given to
  // its cheapest row when that row has no column yet. Keeps the invariant that an assigned
  // row's column minimises its reduced cost c_ij - v_j. Returns the unassigned rows.
  std::vector<int> ReduceColumns() {
    std::vector<int> matches(n_, 0);
    for (int column = n_ - 1; column >= 0; --column) {
      int best_row = 0;
      double best = Cost(0, column);
      for (int row = 1; row < n_; ++row) {
        const double c = Cost(row, column);
        if (c < best) best = c, best_row = row;
      }
      price_[column] = best;
      if (++matches[best_row] == 1) {
        row_to_column_[best_row] = column;
        column_to_row_[column] = best_row;
      }
    }
    std::vector<int> free_rows;
    for (int row = 0; row < n_; ++row) {
      if (matches[row] == 0) {
        free_rows.push_back(row);
      } else if (matches[row] == 1) {
        const int own = row_to_column_[row];
        double least = kInfinity;
        for (int column = 0; column < n_; ++column) {
          if (column != own) least = std::min(least, Cost(row, column) - price_[column]);
        }
        if (std::isfinite(least)) price_[own] -= least;
      }
    }
    return free_rows;
  }

  // One pass of augmenting row reduction: each free row takes its cheapest column, lowering
  // that column's price to the second-cheapest, and frees the column's previous row.
  std::vector<int> AugmentingRowReduction(std::vector<int> free_rows) {
    const size_t count = free_rows.size();
    size_t next = 0, kept = 0;
    // Floating-point ties can make a row bounce between columns for long; the rows still
    // free after this budget go to the (always exact) Dijkstra augmentation.
    size_t budget = 8 * static_cast<size_t>(n_) + 64;
    while (next < count) {
      if (budget-- == 0) {
        while (next < count) free_rows[kept++] = free_rows[next++];
        break;
      }
      const int row = free_rows[next++];
      double least = Cost(row, 0) - price_[0], second = kInfinity;
      int least_column = 0, second_column = -1;
      for (int column = 1; column < n_; ++column) {
        const double reduced = Cost(row, column) - price_[column];
        if (reduced < second) {
          if (reduced >= least) {
            second = reduced, second_column = column;
          } else {
            second = least, second_column = least_column;
            least = reduced, least_column = column;
          }
        }
      }
      int column = least_column;
      int previous = column_to_row_[column];
      const bool strict = least < second;
      if (strict) {
        price_[column] -= second - least;
      } else if (previous >= 0 && second_column >= 0) {
        column = second_column;
        previous = column_to_row_[column];
      }
      row_to_column_[row] = column;
      column_to_row_[column] = row;
      if (previous >= 0) {
        row_to_column_[previous] = -1;
        if (strict) {
          free_rows[--next] = previous;  // continue with the row just freed
        } else {
          free_rows[kept++] = previous;
        }
      }
    }
    free_rows.resize(kept);
    return free_rows;
  }

  // Dijkstra search for the shortest augmenting path from `start` in reduced costs, then
  // price update and augmentation along the path.
  void Augment(int start) {
    std::vector<double>& distance = distance_;
    std::vector<int>& predecessor = predecessor_;
    std::vector<int>& columns = columns_;
    distance.resize(n_), predecessor.resize(n_), columns.resize(n_);
    for (int column = 0; column < n_; ++column) {
      columns[column] = column;
      distance[column] = Cost(start, column) - price_[column];
      predecessor[column] = start;
    }
    // columns[0, low): done; [low, up): at the current minimum distance; [up, n): the rest.
    int low = 0, up = 0, last = 0, end_column = -1;
    double minimum = 0;
    while (end_column < 0) {
      if (up == low) {
        last = low - 1;
        minimum = distance[columns[up++]];
        for (int k = up; k < n_; ++k) {
          const int column = columns[k];
          const double d = distance[column];
          if (d <= minimum) {
            if (d < minimum) up = low, minimum = d;
            columns[k] = columns[up];
            columns[up++] = column;
          }
        }
        for (int k = low; k < up; ++k) {
          if (column_to_row_[columns[k]] < 0) {
            end_column = columns[k];
            break;
          }
        }
        if (end_column >= 0) break;
      }
      const int scanned = columns[low++];
      const int row = column_to_row_[scanned];
      const double offset = Cost(row, scanned) - price_[scanned] - minimum;
      for (int k = up; k < n_; ++k) {
        const int column = columns[k];
        const double d = Cost(row, column) - price_[column] - offset;
        if (d < distance[column]) {
          distance[column] = d;
          predecessor[column] = row;
          if (d == minimum) {
            if (column_to_row_[column] < 0) {
              end_column = column;
              break;
            }
            columns[k] = columns[up];
            columns[up++] = column;
          }
        }
      }
    }
    for (int k = 0; k <= last; ++k) {
      const int column = columns[k];
      price_[column] += distance[column] - minimum;
    }
    int column = end_column;
    while (true) {
      const int row = predecessor[column];
      column_to_row_[column] = row;
      const int previous = row_to_column_[row];
      row_to_column_[row] = column;
      if (row == start) break;
      column = previous;
    }
  }

  const double* cost_;
  int n_;
  std::vector<int> row_to_column_;
  std::vector<int> column_to_row_;
  std::vector<double> price_;
  std::vector<double> distance_;
  std::vector<int> predecessor_;
  std::vector<int> columns_;
};

}  // namespace

std::vector<int> SolveAssignment(const double* cost, int n) {
  GRAIN_CHECK(n >= 1);
  if (n == 1) return {0};
  return AssignmentSolver(cost, n).Solve();
}

}  // namespace grain
