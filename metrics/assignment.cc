#include "metrics/assignment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "common/error.h"

namespace grain {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr int kBlock = 64;  // columns per block of the running minima

// Costs of a dense row-major matrix.
class MatrixCosts {
 public:
  MatrixCosts(const double* cost, int n) : cost_(cost), n_(n) {}
  int size() const { return n_; }
  // The costs of one row, as a callable column -> cost.
  auto Row(int row) const {
    const double* values = cost_ + static_cast<size_t>(row) * n_;
    return [values](int column) { return values[column]; };
  }

 private:
  const double* cost_;
  int n_;
};

// Squared distances |x_i - y_j|^2, computed when needed: no n x n matrix, and the loops
// over a row read only y (which stays in cache) instead of a matrix row from memory.
class SquaredDistanceCosts {
 public:
  SquaredDistanceCosts(const Positionsd& x, const Positionsd& y) : x_(x), y0_(y.col(0)), y1_(y.col(1)), y2_(y.col(2)) {}
  int size() const { return static_cast<int>(x_.rows()); }
  auto Row(int row) const {
    const double x0 = x_(row, 0), x1 = x_(row, 1), x2 = x_(row, 2);
    const double *y0 = y0_.data(), *y1 = y1_.data(), *y2 = y2_.data();
    return [=](int column) {
      const double d0 = x0 - y0[column], d1 = x1 - y1[column], d2 = x2 - y2[column];
      return d0 * d0 + d1 * d1 + d2 * d2;
    };
  }

 private:
  const Positionsd& x_;
  Eigen::VectorXd y0_, y1_, y2_;
};

// The two smallest reduced costs of a row and their columns (first index on ties).
struct TwoSmallest {
  double least = kInfinity, second = kInfinity;
  int least_column = -1, second_column = -1;
};

// Jonker & Volgenant's method. Invariant throughout: an assigned row's column minimises
// the row's reduced cost c_ij - v_j over all columns (v = price_), which is what makes the
// Dijkstra searches valid.
template <class Costs>
class AssignmentSolver {
 public:
  explicit AssignmentSolver(const Costs& costs)
      : costs_(costs),
        n_(costs.size()),
        blocks_((n_ + kBlock - 1) / kBlock),
        row_to_column_(n_, -1),
        column_to_row_(n_, -1),
        price_(n_),
        values_(n_),
        block_minimum_(blocks_),
        predecessor_(n_) {}

  std::vector<int> Solve(const double* prices, const WarmPrices& warm_prices) {
    std::vector<int> free_rows = Reduce(prices);
    if (!prices && warm_prices && free_rows.size() > static_cast<size_t>(n_) / 4) {
      // Far-apart distributions: most rows would need a long search. Start again from
      // near-optimal prices.
      const std::vector<double> warm = warm_prices();
      GRAIN_CHECK(warm.size() == static_cast<size_t>(n_));
      if (std::all_of(warm.begin(), warm.end(), [](double p) { return std::isfinite(p); })) {
        std::fill(row_to_column_.begin(), row_to_column_.end(), -1);
        std::fill(column_to_row_.begin(), column_to_row_.end(), -1);
        free_rows = Reduce(warm.data());
      }
    }
    for (int row : free_rows) Augment(row);
    return row_to_column_;
  }

 private:
  // Initial reductions (from `prices` when given), then two passes of augmenting row
  // reduction. Returns the rows left for augmentation.
  std::vector<int> Reduce(const double* prices) {
    std::vector<int> free_rows = prices ? ReduceRows(prices) : ReduceColumns();
    for (int pass = 0; pass < 2 && !free_rows.empty(); ++pass) {
      free_rows = AugmentingRowReduction(free_rows);
    }
    return free_rows;
  }

  // values_ = c_row,j - price_j - offset for every column, with block minima; vectorised.
  // Returns the minimum.
  double LoadReducedCosts(int row, double offset) {
    const auto cost = costs_.Row(row);
    const double* price = price_.data();
    double* values = values_.data();
    double minimum = kInfinity;
    for (int block = 0; block < blocks_; ++block) {
      const int end = std::min(n_, (block + 1) * kBlock);
      double least = kInfinity;
#pragma omp simd reduction(min : least)
      for (int j = block * kBlock; j < end; ++j) {
        values[j] = cost(j) - price[j] - offset;
        least = values[j] < least ? values[j] : least;
      }
      block_minimum_[block] = least;
      minimum = least < minimum ? least : minimum;
    }
    return minimum;
  }

  // The first column whose value equals `minimum` (a block minimum).
  int FirstColumnAt(double minimum) const {
    int block = 0;
    while (block < blocks_ && !(block_minimum_[block] == minimum)) ++block;
    GRAIN_CHECK(block < blocks_);  // finite costs and prices always have a minimum
    int column = block * kBlock;
    while (!(values_[column] == minimum)) ++column;
    return column;
  }

  TwoSmallest SmallestReducedCosts(int row) {
    TwoSmallest result;
    result.least = LoadReducedCosts(row, 0.0);
    result.least_column = FirstColumnAt(result.least);
    const int least_block = result.least_column / kBlock;
    int second_block = -1;
    for (int block = 0; block < blocks_; ++block) {
      if (block != least_block && block_minimum_[block] < result.second) {
        result.second = block_minimum_[block], second_block = block;
      }
    }
    // Within the least column's block the second smallest may also be.
    const int end = std::min(n_, (least_block + 1) * kBlock);
    for (int j = least_block * kBlock; j < end; ++j) {
      if (j != result.least_column && values_[j] < result.second) {
        result.second = values_[j], result.second_column = j, second_block = -1;
      }
    }
    if (second_block >= 0) {
      int column = second_block * kBlock;
      while (!(values_[column] == result.second)) ++column;
      result.second_column = column;
    }
    return result;
  }

  // Column reduction and reduction transfer: prices v_j = min_i c_ij, each column given to
  // its cheapest row when that row has no column yet. Returns the unassigned rows.
  std::vector<int> ReduceColumns() {
    std::vector<int> matches(n_, 0);
    std::vector<int> best_row(n_, 0);
    std::fill(price_.begin(), price_.end(), kInfinity);
    // Row by row, so that the inner loop is contiguous over columns.
    for (int row = 0; row < n_; ++row) {
      const auto cost = costs_.Row(row);
      for (int column = 0; column < n_; ++column) {
        const double c = cost(column);
        if (c < price_[column]) price_[column] = c, best_row[column] = row;
      }
    }
    for (int column = n_ - 1; column >= 0; --column) {
      const int row = best_row[column];
      if (++matches[row] == 1) {
        row_to_column_[row] = column;
        column_to_row_[column] = row;
      }
    }
    std::vector<int> free_rows;
    for (int row = 0; row < n_; ++row) {
      if (matches[row] == 0) {
        free_rows.push_back(row);
      } else if (matches[row] == 1) {
        // Reduction transfer: lower the own column's price to tie with the next best.
        const TwoSmallest two = SmallestReducedCosts(row);
        const int own = row_to_column_[row];
        const double other = two.least_column == own ? two.second : two.least;
        if (std::isfinite(other)) price_[own] -= other - values_[own];
      }
    }
    return free_rows;
  }

  // Takes the given prices; each row claims the column minimising its reduced cost when no
  // other row has. Returns the unassigned rows.
  std::vector<int> ReduceRows(const double* prices) {
    price_.assign(prices, prices + n_);
    std::vector<int> free_rows;
    for (int row = 0; row < n_; ++row) {
      const int column = FirstColumnAt(LoadReducedCosts(row, 0.0));
      if (column_to_row_[column] < 0) {
        row_to_column_[row] = column;
        column_to_row_[column] = row;
      } else {
        free_rows.push_back(row);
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
      const TwoSmallest two = SmallestReducedCosts(row);
      int column = two.least_column;
      int previous = column_to_row_[column];
      const bool strict = two.least < two.second;
      if (strict) {
        price_[column] -= two.second - two.least;
      } else if (previous >= 0 && two.second_column >= 0) {
        column = two.second_column;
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
  // price update and augmentation along the path. The columns are scanned in index order
  // with contiguous loads (the compiler vectorises the relaxation); a settled column's
  // label is NaN, which no comparison selects.
  void Augment(int start) {
    double* distance = values_.data();
    int* predecessor = predecessor_.data();
    const double* price = price_.data();
    settled_.clear();
    double minimum = LoadReducedCosts(start, 0.0);
    std::fill(predecessor_.begin(), predecessor_.end(), start);
    int end_column = -1;
    while (true) {
      const int column = FirstColumnAt(minimum);
      settled_.push_back({column, minimum});
      const int row = column_to_row_[column];
      if (row < 0) {
        end_column = column;
        break;
      }
      const auto row_cost = costs_.Row(row);
      const double offset = row_cost(column) - price[column] - minimum;
      distance[column] = std::numeric_limits<double>::quiet_NaN();
      // Relax the columns through `row`, block by block, keeping the block minima.
      minimum = kInfinity;
      for (int block = 0; block < blocks_; ++block) {
        const int end = std::min(n_, (block + 1) * kBlock);
        double least = kInfinity;
#pragma omp simd reduction(min : least)
        for (int j = block * kBlock; j < end; ++j) {
          const double label = row_cost(j) - price[j] - offset;
          const bool shorter = label < distance[j];
          distance[j] = shorter ? label : distance[j];
          predecessor[j] = shorter ? row : predecessor[j];
          least = distance[j] < least ? distance[j] : least;
        }
        block_minimum_[block] = least;
        minimum = least < minimum ? least : minimum;
      }
    }
    // Prices of the settled columns move by their distance below the path's length.
    for (const auto& [column, label] : settled_) price_[column] += label - minimum;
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

  const Costs& costs_;
  int n_;
  int blocks_;
  std::vector<int> row_to_column_;
  std::vector<int> column_to_row_;
  std::vector<double> price_;
  std::vector<double> values_;                   // [n] reduced costs of a row, or Dijkstra labels
                                                 // (NaN once settled)
  std::vector<double> block_minimum_;            // minimum of values_ in each block of columns
  std::vector<int> predecessor_;                 // [n] the row through which a column was reached
  std::vector<std::pair<int, double>> settled_;  // columns settled by a search, with labels
};

}  // namespace

std::vector<int> SolveAssignment(const double* cost, int n, const double* prices) {
  GRAIN_CHECK(n >= 1);
  if (n == 1) return {0};
  const MatrixCosts costs(cost, n);
  return AssignmentSolver<MatrixCosts>(costs).Solve(prices, {});
}

std::vector<int> SolveSquaredDistanceAssignment(const Positionsd& x, const Positionsd& y,
                                                const WarmPrices& warm_prices) {
  GRAIN_CHECK(x.rows() >= 1 && x.rows() == y.rows());
  if (x.rows() == 1) return {0};
  const SquaredDistanceCosts costs(x, y);
  return AssignmentSolver<SquaredDistanceCosts>(costs).Solve(nullptr, warm_prices);
}

}  // namespace grain
