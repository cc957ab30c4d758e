#include "scene/pchip.h"

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace grain {
namespace {

TEST(PchipTest, MatchesScipyPchipInterpolateOnReferenceCases) {
  const auto reference = testing::ReadJson(testing::DataPath("pchip/reference.json"));
  for (const auto& c : reference["cases"]) {
    const auto knots_x = c["knots_x"].get<std::vector<double>>();
    const auto knots_y = c["knots_y"].get<std::vector<double>>();
    const auto eval_x = c["eval_x"].get<std::vector<double>>();
    const auto expected = c["eval_y"].get<std::vector<double>>();
    const auto expected_slopes = c["knot_slopes"].get<std::vector<double>>();
    const auto slopes = PchipSlopes(knots_x, knots_y);
    for (size_t k = 0; k < slopes.size(); ++k) {
      EXPECT_NEAR(slopes[k], expected_slopes[k], 1e-12 * std::max(1.0, std::abs(expected_slopes[k])))
          << c["name"] << " knot " << k;
    }
    const auto values = PchipInterpolate(knots_x, knots_y, eval_x);
    for (size_t i = 0; i < values.size(); ++i) {
      EXPECT_NEAR(values[i], expected[i], 1e-12 * std::max(1.0, std::abs(expected[i])))
          << c["name"] << " at " << eval_x[i];
    }
  }
}

TEST(PchipTest, MonotoneDataGiveMonotoneValuesWithoutOvershoot) {
  const std::vector<double> x = {0, 1, 2, 3, 10}, y = {0, 0.1, 5, 5.2, 9};
  std::vector<double> at;
  for (int i = 0; i <= 1000; ++i) at.push_back(10.0 * i / 1000);
  const auto values = PchipInterpolate(x, y, at);
  for (size_t i = 1; i < values.size(); ++i) EXPECT_GE(values[i], values[i - 1]);
  EXPECT_DOUBLE_EQ(values.front(), 0);
  EXPECT_DOUBLE_EQ(values.back(), 9);
}

TEST(PchipTest, TheJacobianInTheKnotValuesEqualsCentralDifferences) {
  // Harmonic-mean slopes, a sign change (slope 0), both ends' three-point estimates and an
  // end held at 3 delta; the reference cases besides.
  std::vector<std::vector<double>> cases_y = {
      {0, 0.3, 0.5, 0.2, -0.4, -0.5, 0.1}, {0, 0.1, 0.9, 1.0, 1.05, 1.3, 1.31}, {0, -0.2, 0.5, 0.55, 0.45, 0.2, 0.6}};
  const std::vector<double> knots_x = {0, 50, 100, 150, 200, 250, 300};
  std::vector<double> x;
  for (int t = 0; t <= 300; t += 7) x.push_back(t);
  int checked = 0;
  for (const auto& knots_y : cases_y) {
    const Eigen::MatrixXd jacobian = PchipJacobian(knots_x, knots_y, x);
    ASSERT_EQ(jacobian.rows(), static_cast<Eigen::Index>(x.size()));
    ASSERT_EQ(jacobian.cols(), 7);
    const double h = 1e-7;
    for (size_t k = 0; k < knots_y.size(); ++k) {
      std::vector<double> plus = knots_y, minus = knots_y;
      plus[k] += h, minus[k] -= h;
      const std::vector<double> a = PchipInterpolate(knots_x, plus, x), b = PchipInterpolate(knots_x, minus, x);
      for (size_t i = 0; i < x.size(); ++i) {
        EXPECT_NEAR(jacobian(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)), (a[i] - b[i]) / (2 * h), 1e-6)
            << "knot " << k << " at " << x[i];
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 3 * 7 * 43);
}

}  // namespace
}  // namespace grain
