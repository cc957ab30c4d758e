#include "metrics/wasserstein.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <gtest/gtest.h>

#include "common/error.h"
#include "formats/npy.h"
#include "metrics/assignment.h"
#include "metrics/sinkhorn.h"
#include "tests/test_util.h"

namespace grain {
namespace {

using testing::DataPath;
using testing::RandomCloud;

// The optimal cost sum by trying every permutation.
double BruteForceCostSum(const Positionsd& x, const Positionsd& y) {
  std::vector<int> permutation(x.rows());
  std::iota(permutation.begin(), permutation.end(), 0);
  double best = INFINITY;
  do {
    double sum = 0;
    for (int i = 0; i < x.rows(); ++i) sum += (x.row(i) - y.row(permutation[i])).squaredNorm();
    best = std::min(best, sum);
  } while (std::next_permutation(permutation.begin(), permutation.end()));
  return best;
}

TEST(ExactW2Test, MatchesScipyAndPotOnReferenceClouds) {
  const auto reference = testing::ReadJson(DataPath("ot/reference.json"))["exact_w2"];
  const Positionsd x = ReadPositions(DataPath("ot/ot_N500_x.npy"));
  const Positionsd y = ReadPositions(DataPath("ot/ot_N500_y.npy"));
  const ExactW2Result result = ExactW2(x, y);
  const double cost_sum = reference["cost_sum"].get<double>();
  EXPECT_NEAR(result.cost_sum, cost_sum, 1e-12 * cost_sum);
  EXPECT_NEAR(result.w2_squared, reference["w2_squared_mean"].get<double>(), 1e-12 * result.w2_squared);
  EXPECT_NEAR(result.w2, reference["w2"].get<double>(), 1e-12 * result.w2);
}

TEST(ExactW2Test, EqualsBruteForceOverAllPermutationsForUpToSevenPoints) {
  for (int n = 1; n <= 7; ++n) {
    for (uint64_t seed = 0; seed < 20; ++seed) {
      const Positionsd x = RandomCloud(n, 100 * n + seed), y = RandomCloud(n, 5000 + 100 * n + seed);
      const double truth = BruteForceCostSum(x, y);
      EXPECT_NEAR(ExactW2(x, y).cost_sum, truth, 1e-12 * truth) << "n=" << n << " seed=" << seed;
    }
  }
}

TEST(ExactW2Test, MatchingIsAPermutationWhoseCostIsTheReportedSum) {
  const Positionsd x = RandomCloud(300, 21), y = RandomCloud(300, 22);
  const ExactW2Result result = ExactW2(x, y);
  std::vector<int> sorted = result.match;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < 300; ++i) ASSERT_EQ(sorted[i], i);
  double sum = 0;
  for (int i = 0; i < 300; ++i) sum += (x.row(i) - y.row(result.match[i])).squaredNorm();
  EXPECT_DOUBLE_EQ(sum, result.cost_sum);
}

TEST(ExactW2Test, TranslatingBothCloudsLeavesW2Unchanged) {
  const Positionsd x = RandomCloud(200, 23), y = RandomCloud(200, 24);
  const Eigen::RowVector3d shift(0.3, -1.2, 0.7);
  const double moved = ExactW2(x.rowwise() + shift, y.rowwise() + shift).w2;
  EXPECT_NEAR(moved, ExactW2(x, y).w2, 1e-12);
}

TEST(ExactW2Test, W2OfACloudAndItsTranslateIsTheTranslationLength) {
  // Translation is the optimal map between a cloud and its translate (Brenier).
  const Positionsd x = RandomCloud(250, 25);
  const Eigen::RowVector3d shift(0.004, -0.003, 0.012);
  EXPECT_NEAR(ExactW2(x, x.rowwise() + shift).w2, shift.norm(), 1e-12);
}

TEST(ExactW2Test, AgreesWithAssignmentOnAdversarialCosts) {
  // Integer costs with many ties exercise the tie-breaking paths of the solver.
  for (uint64_t seed = 0; seed < 30; ++seed) {
    const int n = 7;
    std::mt19937_64 generator(seed);
    std::vector<double> cost(n * n);
    for (double& c : cost) c = static_cast<double>(generator() % 3);
    const std::vector<int> match = SolveAssignment(cost.data(), n);
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += cost[i * n + match[i]];
    std::vector<int> permutation(n);
    std::iota(permutation.begin(), permutation.end(), 0);
    double best = INFINITY;
    do {
      double s = 0;
      for (int i = 0; i < n; ++i) s += cost[i * n + permutation[i]];
      best = std::min(best, s);
    } while (std::next_permutation(permutation.begin(), permutation.end()));
    EXPECT_EQ(sum, best) << "seed " << seed;
  }
}

TEST(ExactW2Test, AnyStartingPricesGiveTheSameOptimum) {
  // Prices only change where the solver starts; the optimum is the same.
  const Positionsd x = RandomCloud(150, 31), y = RandomCloud(150, 32);
  std::vector<double> cost(150 * 150);
  for (int i = 0; i < 150; ++i) {
    for (int j = 0; j < 150; ++j) cost[i * 150 + j] = (x.row(i) - y.row(j)).squaredNorm();
  }
  const auto sum_of = [&](const std::vector<int>& match) {
    double sum = 0;
    for (int i = 0; i < 150; ++i) sum += cost[i * 150 + match[i]];
    return sum;
  };
  const double cold = sum_of(SolveAssignment(cost.data(), 150));
  std::mt19937_64 generator(33);
  std::uniform_real_distribution<double> price(-0.05, 0.05);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<double> prices(150);
    for (double& p : prices) p = price(generator);
    EXPECT_NEAR(sum_of(SolveAssignment(cost.data(), 150, prices.data())), cold, 1e-14);
  }
}

TEST(ExactW2Test, FarApartCloudsTakeWarmPricesAndStayExact) {
  // A cloud and its translate by far more than its size: nearly every column's cheapest
  // row is the same extreme point, so the warm start is taken; the matching must still be
  // the translation (W2 = |t|).
  const Positionsd x = RandomCloud(400, 34);
  const Eigen::RowVector3d shift(0.0, 2.0, 0.5);
  const Positionsd y = x.rowwise() + shift;
  bool asked = false;
  const std::vector<int> match = SolveSquaredDistanceAssignment(x, y, [&]() {
    asked = true;
    SinkhornOptions options;
    options.debias = false;
    options.blur = 0.005;
    const Eigen::VectorXd potential = 2 * SinkhornDivergence(x, y, options).g_ab;
    return std::vector<double>(potential.data(), potential.data() + potential.size());
  });
  EXPECT_TRUE(asked);
  for (int i = 0; i < 400; ++i) EXPECT_EQ(match[i], i);
  EXPECT_NEAR(ExactW2(x, y).w2, shift.norm(), 1e-12);
}

TEST(ExactW2Test, CoordinatesTooLargeToSquareAreUserErrors) {
  Positionsd x = RandomCloud(5, 60);
  x(2, 0) = 1e160;
  EXPECT_THROW(ExactW2(x, RandomCloud(5, 61)), UserError);
}

TEST(ExactW2Test, UnequalSizesErrorSuggestsSinkhorn) {
  try {
    ExactW2(RandomCloud(10, 1), RandomCloud(11, 2));
    FAIL() << "expected a UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("Sinkhorn"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace grain
