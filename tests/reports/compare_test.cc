#include "reports/compare.h"

#include <gtest/gtest.h>

namespace grain {
namespace {

TEST(ToleranceOfTest, AKeyCoversWholeSegmentsOnlySoKEqualsOneDoesNotCoverKEqualsTen) {
  const std::map<std::string, double> tolerances = {{"default", 0.05}, {"evaluate/K=1", 0.5}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1/test/mean_sinkhorn", tolerances), 0.5);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=10/test/mean_sinkhorn", tolerances), 0.05);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1", tolerances), 0.5);
}

TEST(ToleranceOfTest, AStageKeyDoesNotCoverAModelWhoseNameItBegins) {
  // "evaluate/K" is a model named K, not every model whose name begins with K.
  const std::map<std::string, double> tolerances = {{"evaluate/K", 0.3}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1/valid/final_w2", tolerances), 0.10);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K/valid/final_w2", tolerances), 0.3);
}

TEST(ToleranceOfTest, TheLongestMatchingKeyWinsAndATrailingSlashIsASegmentBoundary) {
  const std::map<std::string, double> tolerances = {
      {"evaluate/", 0.2}, {"evaluate/base", 0.4}, {"evaluate/base/test", 0.01}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base/test/final_w2", tolerances), 0.01);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base/valid/final_w2", tolerances), 0.4);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base2/valid/final_w2", tolerances), 0.2);
  EXPECT_DOUBLE_EQ(ToleranceOf("plan/case0/seed0/sinkhorn_optimal", tolerances), 0.10);
}

}  // namespace
}  // namespace grain
