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

}  // namespace
}  // namespace grain
