#include "metrics/fast_exp.h"

#include <cmath>

#include <gtest/gtest.h>

namespace grain {
namespace {

TEST(FastExpTest, AgreesWithLibmToSixTenthsOfAnUlpScaleOnTheWholeRange) {
  double worst = 0;
  for (int i = 0; i <= 2000000; ++i) {
    const double x = -700.0 * i / 2000000.0;
    const double exact = std::exp(x);
    worst = std::max(worst, std::abs(ExpNonPositive(x) - exact) / exact);
  }
  EXPECT_LT(worst, 6e-16);
  EXPECT_EQ(ExpNonPositive(0.0), 1.0);
}

TEST(FastExpTest, ClampsBelowMinus700InsteadOfUnderflowing) {
  EXPECT_EQ(ExpNonPositive(-1e6), ExpNonPositive(-700.0));
  EXPECT_GT(ExpNonPositive(-INFINITY), 0.0);
  EXPECT_LT(ExpNonPositive(-INFINITY), 1e-300);
}

}  // namespace
}  // namespace grain
