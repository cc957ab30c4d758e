#include "common/fields.h"

#include <cmath>

#include <gtest/gtest.h>

namespace grain {
namespace {

TEST(BoundsTest, ContainsRespectsOpenAndClosedEnds) {
  EXPECT_FALSE(Bounds::Positive().Contains(0));
  EXPECT_TRUE(Bounds::Positive().Contains(1e-300));
  EXPECT_TRUE(Bounds::Closed(0, 1).Contains(1));
  EXPECT_FALSE(Bounds::Open(0, 1).Contains(1));
  EXPECT_TRUE(Bounds::OneOf({1, 2}).Contains(2));
  EXPECT_FALSE(Bounds::OneOf({1, 2}).Contains(3));
  EXPECT_FALSE(Bounds::Any().Contains(std::nan("")));
}

TEST(BoundsTest, DescribeReadsAsARange) {
  EXPECT_EQ(Bounds::Positive().Describe(), "> 0");
  EXPECT_EQ(Bounds::Open(0, 1).Describe(), "in (0, 1)");
  EXPECT_EQ(Bounds::Closed(0, 0.5).Describe(), "in [0, 0.5]");
  EXPECT_EQ(Bounds::OneOf({1, 2}).Describe(), "one of 1, 2");
  EXPECT_EQ(Bounds::AtLeast(3).Describe(), ">= 3");
}

TEST(FormatNumberTest, RoundTripsExactly) {
  for (double value : {0.05, 1.0 / 3.0, 1e-300, 123456789.125, -0.0025}) {
    EXPECT_EQ(std::stod(FormatNumber(value)), value);
  }
}

}  // namespace
}  // namespace grain
