#include "metrics/softmin.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace grain {
namespace {

// The softmin and the plan's averages computed the plain way, one row at a time.
struct BruteForce {
  double softmin = 0;
  Eigen::RowVector3d gradient = Eigen::RowVector3d::Zero(), barycenter = Eigen::RowVector3d::Zero();
  double cost = 0;
};

BruteForce Brute(int p, double eps, const Eigen::RowVector3d& x, const Positionsd& y, const Eigen::VectorXd& h) {
  Eigen::VectorXd logits(y.rows()), cost(y.rows());
  for (Eigen::Index j = 0; j < y.rows(); ++j) {
    const double d = (x - y.row(j)).norm();
    cost(j) = p == 2 ? 0.5 * d * d : d;
    logits(j) = h(j) - cost(j) / eps;
  }
  const double top = logits.maxCoeff();
  const Eigen::VectorXd w = (logits.array() - top).exp();
  const double sum = w.sum();
  BruteForce out;
  out.softmin = -eps * (top + std::log(sum));
  for (Eigen::Index j = 0; j < y.rows(); ++j) {
    const Eigen::RowVector3d d = x - y.row(j);
    out.gradient += w(j) / sum * (p == 2 ? d : Eigen::RowVector3d(d / d.norm()));
    out.barycenter += w(j) / sum * y.row(j);
    out.cost += w(j) / sum * cost(j);
  }
  return out;
}

TEST(SoftminTest, ThePlansBarycentreGradientAndCostMatchTheSumsComputedOneRowAtATime) {
  const Positionsd x = testing::RandomCloud(37, 1), y = testing::RandomCloud(53, 2, {0.2, 0.1, 0.1}, {0.05, 0, 0});
  std::mt19937_64 generator(3);
  const Eigen::VectorXd h = testing::RandomNormal<Eigen::VectorXd>(53, 1, &generator);
  for (int p : {1, 2}) {
    for (double eps : {0.0025, 0.05}) {
      Eigen::VectorXd out(x.rows()), cost;
      Positionsd gradient, barycenter;
      Softmin(p, eps, x, ColumnPoints(y), h, &out, {&gradient, &cost, &barycenter});
      for (Eigen::Index i = 0; i < x.rows(); ++i) {
        const BruteForce expected = Brute(p, eps, x.row(i), y, h);
        EXPECT_NEAR(out(i), expected.softmin, 1e-12) << "p " << p << " eps " << eps << " row " << i;
        EXPECT_LT((gradient.row(i) - expected.gradient).norm(), 1e-11) << "p " << p << " row " << i;
        EXPECT_LT((barycenter.row(i) - expected.barycenter).norm(), 1e-11) << "p " << p << " row " << i;
        EXPECT_NEAR(cost(i), expected.cost, 1e-12) << "p " << p << " row " << i;
      }
    }
  }
}

}  // namespace
}  // namespace grain
