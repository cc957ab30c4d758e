#include "metrics/chamfer.h"

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/parallel.h"
#include "tests/test_util.h"

namespace grain {
namespace {

using testing::RandomCloud;

double BruteForceMeanNearest(const Positionsd& from, const Positionsd& to) {
  double sum = 0;
  for (Eigen::Index i = 0; i < from.rows(); ++i) {
    sum += (to.rowwise() - from.row(i)).rowwise().squaredNorm().minCoeff();
  }
  return sum / from.rows();
}

TEST(ChamferTest, EqualsAllPairsBruteForce) {
  for (auto [n, m] : {std::pair{1, 1}, std::pair{17, 5}, std::pair{400, 333}, std::pair{1000, 1200}}) {
    const Positionsd a = RandomCloud(n, n), b = RandomCloud(m, 7 * m + 1, {0.1, 0.2, 0.05}, {0.01, 0, 0});
    const ChamferResult result = ChamferDistance(a, b);
    const double a_to_b = BruteForceMeanNearest(a, b), b_to_a = BruteForceMeanNearest(b, a);
    EXPECT_NEAR(result.a_to_b, a_to_b, 1e-14 * a_to_b) << n << "," << m;
    EXPECT_NEAR(result.b_to_a, b_to_a, 1e-14 * b_to_a) << n << "," << m;
    EXPECT_DOUBLE_EQ(result.value, result.a_to_b + result.b_to_a);
  }
}

TEST(ChamferTest, ZeroForACloudAndItselfAndSymmetric) {
  const Positionsd a = RandomCloud(500, 3), b = RandomCloud(400, 4);
  EXPECT_EQ(ChamferDistance(a, a).value, 0.0);
  EXPECT_NEAR(ChamferDistance(a, b).value, ChamferDistance(b, a).value, 1e-18);
}

TEST(ChamferTest, IntegerWeightsEqualRepeatedPoints) {
  // A point of weight 3 counts as three copies of itself in the means.
  const Positionsd a = RandomCloud(20, 5), b = RandomCloud(25, 6);
  Eigen::VectorXd weights = Eigen::VectorXd::Ones(20);
  weights(4) = 3;
  Positionsd repeated(22, 3);
  repeated << a, a.row(4), a.row(4);
  const ChamferResult weighted = ChamferDistance(a, weights, b, Eigen::VectorXd::Ones(25));
  EXPECT_NEAR(weighted.a_to_b, BruteForceMeanNearest(repeated, b), 1e-15);
  EXPECT_NEAR(weighted.b_to_a, BruteForceMeanNearest(b, a), 1e-15);
}

TEST(ChamferTest, ValueDoesNotDependOnThreadCount) {
  const Positionsd a = RandomCloud(1001, 7), b = RandomCloud(999, 8);
  SetThreadCount(1);
  const double one = ChamferDistance(a, b).value;
  SetThreadCount(2);
  EXPECT_EQ(ChamferDistance(a, b).value, one);
}

TEST(ChamferTest, EmptyCloudThrowsUserError) {
  EXPECT_THROW(ChamferDistance(Positionsd(0, 3), RandomCloud(3, 1)), UserError);
}

}  // namespace
}  // namespace grain
