#pragma once
// The kernel of every Sinkhorn iteration: a soft minimum over one cloud, in the log domain.
#include <Eigen/Core>

#include "common/positions.h"

namespace grain {

// The column cloud of a softmin, stored as structure of arrays for vector loads.
struct ColumnPoints {
  explicit ColumnPoints(const Positionsd& points);
  Eigen::ArrayXd x, y, z;  // [M] m
  Eigen::Index size() const { return x.size(); }
};

// What the plan of a softmin gives besides the softmin itself.
struct PlanOutputs {
  Positionsd* gradient = nullptr;    // [N,3] row i: sum_j P_ij grad_x C(row_i, column_j)
  Eigen::VectorXd* cost = nullptr;   // [N] row i: sum_j P_ij C(row_i, column_j)
  Positionsd* barycenter = nullptr;  // [N,3] row i: sum_j P_ij column_j, where the plan takes row i
};

// out_i = -eps * log sum_j exp(h_j - C(row_i, column_j) / eps)   (GeomLoss's softmin),
// computed with the row's maximum taken out, in parallel over rows. With `plan`, also the
// averages under P_ij = exp(h_j - C_ij/eps) / sum_k exp(h_k - C_ik/eps), the row-normalised
// transport plan.
// Requires: p in {1, 2}, eps > 0, h.size() == columns.size(), out sized rows.rows().
void Softmin(int p, double eps, const Positionsd& rows, const ColumnPoints& columns, const Eigen::VectorXd& h,
             Eigen::VectorXd* out, const PlanOutputs& plan = {});

}  // namespace grain
