#pragma once
// The statistics of performance comparisons (issue 27): the Mann-Whitney U test of two sets of
// timings and a bootstrap interval of the relative change of their medians. The test is
// scipy.stats.mannwhitneyu's (two-sided, with its method choice and continuity correction),
// held to scipy's values in tests/data/stats/.
#include <cstdint>
#include <vector>

namespace grain::stats {

double Median(std::vector<double> values);  // of a non-empty set

enum class UMethod {
  kAuto,        // as scipy: exact where either sample has at most 8 values and there are no ties
  kExact,       // the exact null distribution (no ties allowed)
  kAsymptotic,  // the normal approximation with tie and continuity corrections
};

struct UTest {
  double u = 0;  // U of the first sample: pairs (x_i, y_j) with x_i > y_j, ties counting 1/2
  double p = 1;  // two-sided p-value
  // The smallest p the method used could give with samples of these sizes (and these ties):
  // its p at the most extreme U, n1 n2. Where it is not below a threshold, no data could be.
  double smallest_p = 1;
  bool exact = false;
};

// Requires both samples non-empty and finite; kExact requires no ties (GRAIN_CHECK).
UTest MannWhitneyU(const std::vector<double>& x, const std::vector<double>& y, UMethod method = UMethod::kAuto);

struct Interval {
  double low = 0, high = 0;
};

// The percentile bootstrap interval (at `level`, e.g. 0.95) of median(now) / median(base) - 1,
// from `resamples` resamplings of each sample with replacement, by a generator seeded with
// `seed` (the same samples give the same interval). Requires non-empty samples, the base's all
// above 0.
Interval BootstrapRelativeChange(const std::vector<double>& base, const std::vector<double>& now, int resamples,
                                 double level, uint64_t seed);

}  // namespace grain::stats
