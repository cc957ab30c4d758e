// The performance comparison's statistics against outside truths: the Mann-Whitney U test
// against scipy's values (tests/data/stats/, with the command that made them), and the
// bootstrap interval's coverage on samples whose true change is known.
#include "reports/statistics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace grain {
namespace {

std::vector<double> Values(const nlohmann::json& array) { return array.get<std::vector<double>>(); }

TEST(MannWhitneyTest, UAndTwoSidedPEqualScipysForEveryCaseAndMethod) {
  const auto reference = testing::ReadJson(testing::DataPath("stats/mannwhitneyu.json"));
  int checked = 0;
  for (const auto& c : reference["cases"]) {
    const std::vector<double> x = Values(c["x"]), y = Values(c["y"]);
    for (const auto& [name, method] : {std::pair{"auto", stats::UMethod::kAuto},
                                       {"exact", stats::UMethod::kExact},
                                       {"asymptotic", stats::UMethod::kAsymptotic}}) {
      if (!c.contains(name)) continue;
      const stats::UTest t = stats::MannWhitneyU(x, y, method);
      EXPECT_DOUBLE_EQ(t.u, c[name]["u"].get<double>()) << c["name"] << ", " << name;
      EXPECT_NEAR(t.p, c[name]["p"].get<double>(), 1e-12 + 1e-9 * c[name]["p"].get<double>())
          << c["name"] << ", " << name;
      ++checked;
    }
  }
  EXPECT_GE(checked, 25);
}

// The exact distribution against brute force: every way of ordering m values of x among n of
// y, the share whose U is at least as far from m n / 2 as the observed one.
TEST(MannWhitneyTest, TheExactPValueIsTheShareOfOrderingsAsExtremeAsTheObservedOne) {
  const int m = 5, n = 7;
  // x takes positions `mask` among 0 .. m + n - 1; U counts the y values below each x.
  const auto u_of = [&](unsigned mask) {
    int u = 0, ys_below = 0;
    for (int position = 0; position < m + n; ++position) {
      if (mask >> position & 1u) {
        u += ys_below;
      } else {
        ++ys_below;
      }
    }
    return u;
  };
  for (unsigned observed : {0b000000011111u, 0b000101010101u, 0b110100010010u}) {
    std::vector<double> x, y;
    for (int position = 0; position < m + n; ++position) (observed >> position & 1u ? x : y).push_back(position);
    const double distance = std::abs(u_of(observed) - m * n / 2.0);
    int extreme = 0, total = 0;
    for (unsigned mask = 0; mask < 1u << (m + n); ++mask) {
      if (__builtin_popcount(mask) != m) continue;
      ++total;
      extreme += std::abs(u_of(mask) - m * n / 2.0) >= distance - 1e-9;
    }
    const stats::UTest t = stats::MannWhitneyU(x, y, stats::UMethod::kExact);
    EXPECT_EQ(t.u, u_of(observed));
    EXPECT_NEAR(t.p, std::min(1.0, static_cast<double>(extreme) / total), 1e-12) << observed;
  }
}

TEST(BootstrapTest, TheIntervalOfTheMediansChangeCoversTheTrueChangeNearItsLevel) {
  // Timings with a 20 % slowdown: lognormal samples whose medians are exactly 1 and 1.2.
  std::mt19937_64 generator(5);
  std::normal_distribution<double> normal(0.0, 0.05);
  const int trials = 400, n = 20;
  int covered = 0;
  double width = 0;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<double> base(n), now(n);
    for (double& v : base) v = std::exp(normal(generator));
    for (double& v : now) v = 1.2 * std::exp(normal(generator));
    const stats::Interval interval = stats::BootstrapRelativeChange(base, now, 2000, 0.95, trial);
    covered += interval.low <= 0.2 && 0.2 <= interval.high;
    width += interval.high - interval.low;
  }
  // The percentile interval of a median is slightly narrow at 20 values; 400 trials put the
  // share within about 1 % of its expectation.
  EXPECT_GE(covered, 0.90 * trials);
  EXPECT_LE(covered, 0.99 * trials);
  std::printf("coverage %.3f, mean width %.4f\n", covered / static_cast<double>(trials), width / trials);
}

TEST(BootstrapTest, TheSameSamplesAndSeedGiveTheSameIntervalAndIdenticalSamplesNoChange) {
  const std::vector<double> a = {1.0, 1.1, 0.9, 1.05, 0.95}, b = {1.3, 1.2, 1.25, 1.35, 1.28};
  const stats::Interval first = stats::BootstrapRelativeChange(a, b, 1000, 0.95, 7);
  const stats::Interval second = stats::BootstrapRelativeChange(a, b, 1000, 0.95, 7);
  EXPECT_EQ(first.low, second.low);
  EXPECT_EQ(first.high, second.high);
  EXPECT_GT(first.low, 0.0);
  const std::vector<double> same(6, 2.5);
  const stats::Interval none = stats::BootstrapRelativeChange(same, same, 500, 0.95, 1);
  EXPECT_EQ(none.low, 0.0);
  EXPECT_EQ(none.high, 0.0);
}

TEST(MedianTest, MedianOfOddAndEvenSizesIsTheMiddleOrTheMeanOfTheTwoMiddles) {
  EXPECT_EQ(stats::Median({3, 1, 2}), 2);
  EXPECT_EQ(stats::Median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(stats::Median({7}), 7);
}

}  // namespace
}  // namespace grain
