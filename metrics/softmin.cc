#include "metrics/softmin.h"

#include <cmath>
#include <limits>
#include <vector>

#include "common/error.h"
#include "metrics/fast_exp.h"

namespace grain {
namespace {

// GeomLoss's tensorized |x-y| is sqrt(clamp_min(|x-y|^2, 1e-8)).
constexpr double kMinSquaredDistance = 1e-8;
constexpr double kMinusInfinity = -std::numeric_limits<double>::infinity();

template <int P>
inline double CostOfSquared(double squared) {
  if constexpr (P == 1) {
    return std::sqrt(squared > kMinSquaredDistance ? squared : kMinSquaredDistance);
  } else {
    return 0.5 * squared;
  }
}

// The columns as the exponent loop reads them. For p = 2 the exponent
//   h_j - |x - y_j|^2 / (2 eps) = [h_j - |y_j|^2/(2 eps)] + x . (y_j / eps) - |x|^2 / (2 eps)
// costs three FMAs per column; the last term is the row's own and is added after the sum.
struct Prepared {
  Eigen::ArrayXd offset, x, y, z;
};

Prepared Prepare(int p, double eps, const ColumnPoints& columns, const Eigen::VectorXd& h) {
  if (p == 1) return {h.array(), columns.x, columns.y, columns.z};
  const double inv_eps = 1.0 / eps;
  const Eigen::ArrayXd squared = columns.x.square() + columns.y.square() + columns.z.square();
  return {h.array() - squared * (0.5 * inv_eps), columns.x * inv_eps, columns.y * inv_eps, columns.z * inv_eps};
}

template <int P>
void SoftminRows(double eps, const Positionsd& rows, const ColumnPoints& columns, const Eigen::VectorXd& h,
                 Eigen::VectorXd* out, const PlanOutputs& plan) {
  const bool with_plan = plan.gradient != nullptr || plan.cost != nullptr || plan.barycenter != nullptr;
  const Eigen::Index n = rows.rows();
  const Eigen::Index m = columns.size();
  const double inv_eps = 1.0 / eps;
  const Prepared prepared = Prepare(P, eps, columns, h);
  const double* offset = prepared.offset.data();
  const double* cx = prepared.x.data();
  const double* cy = prepared.y.data();
  const double* cz = prepared.z.data();
#pragma omp parallel
  {
    // One row's exponents: computed once, then shifted by their maximum and summed.
    std::vector<double> buffer(static_cast<size_t>(m));
    double* e = buffer.data();
#pragma omp for schedule(static)
    for (Eigen::Index i = 0; i < n; ++i) {
      const double x0 = rows(i, 0), x1 = rows(i, 1), x2 = rows(i, 2);
      double peak = kMinusInfinity;
      if constexpr (P == 2) {
#pragma omp simd reduction(max : peak)
        for (Eigen::Index j = 0; j < m; ++j) {
          const double value = offset[j] + x0 * cx[j] + x1 * cy[j] + x2 * cz[j];
          e[j] = value;
          peak = value > peak ? value : peak;
        }
      } else {
#pragma omp simd reduction(max : peak)
        for (Eigen::Index j = 0; j < m; ++j) {
          const double d0 = x0 - cx[j], d1 = x1 - cy[j], d2 = x2 - cz[j];
          const double value = offset[j] - CostOfSquared<1>(d0 * d0 + d1 * d1 + d2 * d2) * inv_eps;
          e[j] = value;
          peak = value > peak ? value : peak;
        }
      }
      const double row_term = P == 2 ? -(x0 * x0 + x1 * x1 + x2 * x2) * (0.5 * inv_eps) : 0.0;
      if (!(peak > kMinusInfinity)) {
        (*out)(i) = std::numeric_limits<double>::infinity();  // no mass at all
        if (plan.gradient) plan.gradient->row(i).setZero();
        if (plan.cost) (*plan.cost)(i) = 0;
        if (plan.barycenter) plan.barycenter->row(i) = rows.row(i);
        continue;
      }
      double sum = 0;
      if (!with_plan) {
#pragma omp simd reduction(+ : sum)
        for (Eigen::Index j = 0; j < m; ++j) sum += ExpNonPositive(e[j] - peak);
        (*out)(i) = -eps * (peak + std::log(sum) + row_term);
        continue;
      }
      // With the plan's weights kept: sum_j P_ij grad_x C(x_i, y_j), which is
      // x_i - sum_j P_ij y_j for p = 2 and sum_j P_ij (x_i - y_j)/|x_i - y_j| for p = 1,
      // and sum_j P_ij C(x_i, y_j).
      // For p = 2 the barycentre is x_i minus the gradient; for p = 1 it is summed apart.
      double g0 = 0, g1 = 0, g2 = 0, cost = 0, b0 = 0, b1 = 0, b2 = 0;
      const double* yx = columns.x.data();
      const double* yy = columns.y.data();
      const double* yz = columns.z.data();
#pragma omp simd reduction(+ : sum, g0, g1, g2, cost, b0, b1, b2)
      for (Eigen::Index j = 0; j < m; ++j) {
        const double w = ExpNonPositive(e[j] - peak);
        sum += w;
        const double d0 = x0 - yx[j], d1 = x1 - yy[j], d2 = x2 - yz[j];
        const double squared = d0 * d0 + d1 * d1 + d2 * d2;
        double scale = w;
        if constexpr (P == 1) {
          // Below the clamp the cost is constant, so its gradient is zero.
          scale = squared > kMinSquaredDistance ? w / std::sqrt(squared) : 0.0;
          b0 += w * yx[j];
          b1 += w * yy[j];
          b2 += w * yz[j];
        }
        g0 += scale * d0;
        g1 += scale * d1;
        g2 += scale * d2;
        cost += w * CostOfSquared<P>(squared);
      }
      (*out)(i) = -eps * (peak + std::log(sum) + row_term);
      if (plan.gradient) {
        (*plan.gradient)(i, 0) = g0 / sum;
        (*plan.gradient)(i, 1) = g1 / sum;
        (*plan.gradient)(i, 2) = g2 / sum;
      }
      if (plan.cost) (*plan.cost)(i) = cost / sum;
      if (plan.barycenter) {
        if constexpr (P == 2) {
          plan.barycenter->row(i) << x0 - g0 / sum, x1 - g1 / sum, x2 - g2 / sum;
        } else {
          plan.barycenter->row(i) << b0 / sum, b1 / sum, b2 / sum;
        }
      }
    }
  }
}

}  // namespace

ColumnPoints::ColumnPoints(const Positionsd& points)
    : x(points.col(0).array()), y(points.col(1).array()), z(points.col(2).array()) {}

void Softmin(int p, double eps, const Positionsd& rows, const ColumnPoints& columns, const Eigen::VectorXd& h,
             Eigen::VectorXd* out, const PlanOutputs& plan) {
  GRAIN_CHECK(p == 1 || p == 2);
  GRAIN_CHECK(eps > 0);
  GRAIN_CHECK(h.size() == columns.size());
  GRAIN_CHECK(out != nullptr && out->size() == rows.rows());
  if (plan.gradient) plan.gradient->resize(rows.rows(), 3);
  if (plan.cost) plan.cost->resize(rows.rows());
  if (plan.barycenter) plan.barycenter->resize(rows.rows(), 3);
  if (p == 1) {
    SoftminRows<1>(eps, rows, columns, h, out, plan);
  } else {
    SoftminRows<2>(eps, rows, columns, h, out, plan);
  }
}

}  // namespace grain
