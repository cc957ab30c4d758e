#include "metrics/softmin.h"

#include <cmath>
#include <limits>
#include <vector>

#include "common/error.h"

namespace grain {
namespace {

// GeomLoss's tensorized |x-y| is sqrt(clamp_min(|x-y|^2, 1e-8)).
constexpr double kMinSquaredDistance = 1e-8;

template <int P>
inline double CostOfSquared(double squared) {
  if constexpr (P == 1) {
    return std::sqrt(squared > kMinSquaredDistance ? squared : kMinSquaredDistance);
  } else {
    return 0.5 * squared;
  }
}

template <int P>
void SoftminRows(double eps, const Positionsd& rows, const ColumnPoints& columns,
                 const Eigen::VectorXd& h, Eigen::VectorXd* out, Positionsd* plan_gradient) {
  const Eigen::Index n = rows.rows();
  const Eigen::Index m = columns.size();
  const double inv_eps = 1.0 / eps;
  const double* cx = columns.x.data();
  const double* cy = columns.y.data();
  const double* cz = columns.z.data();
  const double* hv = h.data();
#pragma omp parallel
  {
    // The exponents of one row: computed once, then shifted by their maximum and summed.
    Eigen::ArrayXd exponent(m);
    double* e = exponent.data();
#pragma omp for schedule(static)
    for (Eigen::Index i = 0; i < n; ++i) {
      const double x0 = rows(i, 0), x1 = rows(i, 1), x2 = rows(i, 2);
      double peak = -std::numeric_limits<double>::infinity();
#pragma omp simd reduction(max : peak)
      for (Eigen::Index j = 0; j < m; ++j) {
        const double d0 = x0 - cx[j], d1 = x1 - cy[j], d2 = x2 - cz[j];
        const double value = hv[j] - CostOfSquared<P>(d0 * d0 + d1 * d1 + d2 * d2) * inv_eps;
        e[j] = value;
        peak = value > peak ? value : peak;
      }
      if (!(peak > -std::numeric_limits<double>::infinity())) {
        (*out)(i) = std::numeric_limits<double>::infinity();  // no mass at all: +inf cost
        if (plan_gradient) plan_gradient->row(i).setZero();
        continue;
      }
      if (plan_gradient == nullptr) {
        const double sum = (exponent - peak).exp().sum();
        (*out)(i) = -eps * (peak + std::log(sum));
        continue;
      }
      exponent = (exponent - peak).exp();
      const double sum = exponent.sum();
      (*out)(i) = -eps * (peak + std::log(sum));
      // sum_j P_ij grad C: p = 2, x_i - sum_j P_ij y_j; p = 1, sum_j P_ij (x_i - y_j)/|x_i - y_j|.
      double g0 = 0, g1 = 0, g2 = 0;
      if constexpr (P == 2) {
        g0 = x0 - (exponent * columns.x).sum() / sum;
        g1 = x1 - (exponent * columns.y).sum() / sum;
        g2 = x2 - (exponent * columns.z).sum() / sum;
      } else {
#pragma omp simd reduction(+ : g0, g1, g2)
        for (Eigen::Index j = 0; j < m; ++j) {
          const double d0 = x0 - cx[j], d1 = x1 - cy[j], d2 = x2 - cz[j];
          const double squared = d0 * d0 + d1 * d1 + d2 * d2;
          // Below the clamp the cost is constant, so its gradient is zero.
          const double w = squared > kMinSquaredDistance ? e[j] / std::sqrt(squared) : 0.0;
          g0 += w * d0;
          g1 += w * d1;
          g2 += w * d2;
        }
        g0 /= sum;
        g1 /= sum;
        g2 /= sum;
      }
      (*plan_gradient)(i, 0) = g0;
      (*plan_gradient)(i, 1) = g1;
      (*plan_gradient)(i, 2) = g2;
    }
  }
}

}  // namespace

ColumnPoints::ColumnPoints(const Positionsd& points)
    : x(points.col(0).array()), y(points.col(1).array()), z(points.col(2).array()) {}

double GroundCost(int p, const double* x, const double* y) {
  const double d0 = x[0] - y[0], d1 = x[1] - y[1], d2 = x[2] - y[2];
  const double squared = d0 * d0 + d1 * d1 + d2 * d2;
  return p == 1 ? CostOfSquared<1>(squared) : CostOfSquared<2>(squared);
}

void Softmin(int p, double eps, const Positionsd& rows, const ColumnPoints& columns,
             const Eigen::VectorXd& h, Eigen::VectorXd* out, Positionsd* plan_gradient) {
  GRAIN_CHECK(p == 1 || p == 2);
  GRAIN_CHECK(eps > 0);
  GRAIN_CHECK(h.size() == columns.size());
  GRAIN_CHECK(out != nullptr && out->size() == rows.rows());
  if (plan_gradient) plan_gradient->resize(rows.rows(), 3);
  if (p == 1) {
    SoftminRows<1>(eps, rows, columns, h, out, plan_gradient);
  } else {
    SoftminRows<2>(eps, rows, columns, h, out, plan_gradient);
  }
}

}  // namespace grain
