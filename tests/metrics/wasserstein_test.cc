#include "metrics/wasserstein.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <tuple>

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

// Clouds of different sizes.

// The same cloud with each point repeated `copies` times in a row.
Positionsd Replicate(const Positionsd& points, int copies) {
  Positionsd replicated(points.rows() * copies, 3);
  for (int i = 0; i < points.rows(); ++i) {
    for (int c = 0; c < copies; ++c) replicated.row(i * copies + c) = points.row(i);
  }
  return replicated;
}

TEST(ExactW2Test, DifferentSizesMatchPotEmd2OnReferenceClouds) {
  const auto reference = testing::ReadJson(DataPath("ot/unequal_reference.json"));
  ASSERT_EQ(reference["cases"].size(), 2u);
  for (const auto& [name, entry] : reference["cases"].items()) {
    const Positionsd x = ReadPositions(DataPath("ot/" + entry["x_file"].get<std::string>()));
    const Positionsd y = ReadPositions(DataPath("ot/" + entry["y_file"].get<std::string>()));
    ASSERT_EQ(x.rows(), entry["n"].get<int>());
    ASSERT_EQ(y.rows(), entry["m"].get<int>());
    ASSERT_NE(x.rows(), y.rows());
    const ExactW2Result result = ExactW2(x, y);
    const double w2_squared = entry["w2_squared"].get<double>();
    EXPECT_NEAR(result.w2_squared, w2_squared, 1e-9 * w2_squared) << name;
    EXPECT_NEAR(result.w2, entry["w2"].get<double>(), 1e-9 * result.w2) << name;
    EXPECT_TRUE(result.match.empty()) << name;
  }
}

TEST(ExactW2Test, DifferentSizesPlanHasTheUniformMarginalsAndTheReportedCost) {
  const int n = 90, m = 35;  // gcd 5: 7 units a point of x, 18 a point of y
  const Positionsd x = RandomCloud(n, 41), y = RandomCloud(m, 42, {0.1, 0.2, 0.05}, {0.02, 0, 0});
  const ExactW2Result result = ExactW2(x, y);
  Eigen::VectorXd from_x = Eigen::VectorXd::Zero(n), to_y = Eigen::VectorXd::Zero(m);
  double cost = 0;
  for (const TransportEntry& entry : result.plan) {
    ASSERT_GT(entry.mass, 0);
    from_x[entry.x] += entry.mass;
    to_y[entry.y] += entry.mass;
    cost += entry.mass * (x.row(entry.x) - y.row(entry.y)).squaredNorm();
  }
  EXPECT_LT((from_x.array() - 1.0 / n).abs().maxCoeff(), 1e-15);
  EXPECT_LT((to_y.array() - 1.0 / m).abs().maxCoeff(), 1e-15);
  EXPECT_NEAR(cost, result.w2_squared, 1e-14 * cost);
  EXPECT_NEAR(result.cost_sum, 630 * result.w2_squared, 1e-12 * result.cost_sum);  // lcm 630
  EXPECT_LE(result.plan.size(), static_cast<size_t>(n + m - 1));                   // a vertex of the polytope
}

TEST(ExactW2Test, WhenOneSizeDividesTheOtherW2EqualsTheAssignmentToTheReplicatedCloud) {
  // Replicating each point of y k times makes the uniform measures equal, so the optimal
  // assignment between x and the replicated y is the brute-force truth.
  for (const auto& [m, copies, seed] : {std::tuple{10, 3, 51}, std::tuple{16, 8, 52}, std::tuple{57, 5, 53},
                                        std::tuple{1, 6, 54}, std::tuple{171, 8, 55}}) {
    const Positionsd x = RandomCloud(m * copies, seed),
                     y = RandomCloud(m, seed + 100, {0.1, 0.2, 0.05}, {0.01, 0.02, 0});
    const ExactW2Result truth = ExactW2(x, Replicate(y, copies));
    const ExactW2Result result = ExactW2(x, y);
    EXPECT_NEAR(result.w2_squared, truth.w2_squared, 1e-12 * truth.w2_squared) << m << " x " << copies;
    EXPECT_NEAR(result.cost_sum, truth.cost_sum, 1e-12 * truth.cost_sum) << m << " x " << copies;
    const ExactW2Result transposed = ExactW2(y, x);
    EXPECT_NEAR(transposed.w2_squared, truth.w2_squared, 1e-12 * truth.w2_squared) << m << " x " << copies;
  }
}

TEST(ExactW2Test, DifferentSizesAgreeWithTheAssignmentBetweenBothCloudsReplicatedToTheLcm) {
  // n = 6 and m = 4 replicated to lcm = 12 points each: x twice, y three times.
  for (uint64_t seed = 0; seed < 10; ++seed) {
    const Positionsd x = RandomCloud(6, 60 + seed), y = RandomCloud(4, 80 + seed);
    const ExactW2Result truth = ExactW2(Replicate(x, 2), Replicate(y, 3));
    const ExactW2Result result = ExactW2(x, y);
    EXPECT_NEAR(result.cost_sum, truth.cost_sum, 1e-12 * truth.cost_sum) << "seed " << seed;
    EXPECT_NEAR(result.w2_squared, truth.w2_squared, 1e-12 * truth.w2_squared) << "seed " << seed;
  }
}

TEST(ExactW2Test, SwappingTheCloudsLeavesW2AndTransposesThePlan) {
  const Positionsd x = RandomCloud(137, 71), y = RandomCloud(500, 72, {0.1, 0.2, 0.05}, {0.03, 0, 0});
  const ExactW2Result forward = ExactW2(x, y), backward = ExactW2(y, x);
  EXPECT_NEAR(forward.w2_squared, backward.w2_squared, 1e-13 * forward.w2_squared);
  EXPECT_NEAR(forward.cost_sum, backward.cost_sum, 1e-13 * forward.cost_sum);
  double backward_cost = 0;
  for (const TransportEntry& entry : backward.plan) {
    backward_cost += entry.mass * (y.row(entry.x) - x.row(entry.y)).squaredNorm();
  }
  EXPECT_NEAR(backward_cost, forward.w2_squared, 1e-13 * forward.w2_squared);
}

TEST(ExactW2Test, OnePointReceivesAllMassAtTheMeanSquaredDistanceToIt) {
  const Positionsd cloud = RandomCloud(40, 73);
  const Positionsd point = RandomCloud(1, 74, {0.1, 0.2, 0.05}, {0.05, 0.1, 0.02});
  const double mean_squared = (cloud.rowwise() - point.row(0)).rowwise().squaredNorm().mean();
  const ExactW2Result one_to_many = ExactW2(point, cloud), many_to_one = ExactW2(cloud, point);
  EXPECT_NEAR(one_to_many.w2_squared, mean_squared, 1e-15 * mean_squared);
  EXPECT_NEAR(many_to_one.w2_squared, mean_squared, 1e-15 * mean_squared);
  EXPECT_NEAR(many_to_one.w2, std::sqrt(mean_squared), 1e-15);
  EXPECT_EQ(one_to_many.plan.size(), 40u);
  for (const TransportEntry& entry : one_to_many.plan) EXPECT_NEAR(entry.mass, 1.0 / 40, 1e-17);
}

TEST(ExactW2Test, DifferentSizesOfFarApartCloudsStayExact) {
  // Far apart, every point of x is nearest the same extreme point of y; the translation
  // still only adds |t|^2 to W2^2 (the cross term averages to zero under either marginal).
  const Positionsd x = RandomCloud(300, 75), y = RandomCloud(70, 76);
  const Eigen::RowVector3d shift(0.0, 2.0, 0.5);
  const double near = ExactW2(x, y).w2_squared;
  const double centred = near - (x.colwise().mean() - y.colwise().mean()).squaredNorm();
  const Positionsd far_y = y.rowwise() + shift;
  const double far = ExactW2(x, far_y).w2_squared;
  const double far_centred = far - (x.colwise().mean() - far_y.colwise().mean()).squaredNorm();
  EXPECT_NEAR(far_centred, centred, 1e-12 * shift.squaredNorm());
}

TEST(ExactW2Test, EmptyOrNonFiniteCloudsOfDifferentSizesAreUserErrorsNamingTheProblem) {
  const auto message = [](const Positionsd& x, const Positionsd& y) -> std::string {
    try {
      ExactW2(x, y);
    } catch (const UserError& e) {
      return e.what();
    }
    return "no UserError";
  };
  EXPECT_NE(message(Positionsd(0, 3), RandomCloud(5, 1)).find("empty"), std::string::npos);
  EXPECT_NE(message(RandomCloud(5, 1), Positionsd(0, 3)).find("empty"), std::string::npos);
  Positionsd with_nan = RandomCloud(7, 2);
  with_nan(3, 1) = NAN;
  EXPECT_NE(message(with_nan, RandomCloud(5, 3)).find("cloud x has NaN"), std::string::npos);
  Positionsd with_infinity = RandomCloud(4, 4);
  with_infinity(0, 2) = INFINITY;
  EXPECT_NE(message(RandomCloud(9, 5), with_infinity).find("cloud y has NaN or infinite"), std::string::npos);
}

}  // namespace
}  // namespace grain
