#pragma once
// Performance in `grain compare` (issue 27): two sets of timings per benchmark (or per study
// timing), compared as Google Benchmark's compare.py and airspeed velocity do: the medians,
// the relative change with a bootstrap 95 % interval, the Mann-Whitney U p-value, and a
// verdict that needs both a small p and a change past a minimum effect, so that noise alone
// (a shared machine, another process for a while) says "no change".
#include <cstdint>
#include <string>
#include <vector>

#include "reports/statistics.h"

namespace grain {

struct PerfOptions {
  // Defaults (docs/reference.md, "Performance comparisons"): p < 0.01 and a change of the
  // medians past 5 %, chosen from the gate's measured noise floor (bench/README.md).
  double alpha = 0.01;
  double min_effect = 0.05;
  bool cpu_time = false;  // compare benchmarks' CPU time instead of their wall time
  // Studies' timings as information only, never a verdict (the smoke gate's: its committed
  // study was timed on another day; the side-by-side perf gate is CI's speed check).
  bool timings_information = false;
  int resamples = 10000;  // of the bootstrap
  uint64_t seed = 1;      // of the bootstrap's generator: the same samples, the same interval
};

enum class PerfVerdict {
  kNoChange,
  kSlower,
  kFaster,
  kTooFewSamples,  // no p below alpha is possible with so few samples (and such ties)
  kOneSideOnly,    // listed, not compared
  kFailed,         // a benchmark that reported an error in the new results
};
std::string ToString(PerfVerdict verdict);

struct PerfChange {
  std::string name;
  std::vector<double> base, now;  // the samples (seconds, or nanoseconds for benchmarks)
  double median_base = 0, median_now = 0;
  double relative = 0;        // median_now / median_base - 1: above 0 is slower
  bool has_relative = false;  // false where a side is empty or a base time is 0
  stats::Interval interval;
  double p = 1;
  PerfVerdict verdict = PerfVerdict::kNoChange;
  bool information = false;  // measured on different machines: shown, never a verdict
  std::string note;          // why there is no verdict, or the machines
};

// The verdict of two samples: kSlower when p < alpha and relative > min_effect, kFaster when
// p < alpha and relative < -min_effect, kTooFewSamples when even the most extreme ordering
// of so many samples (with their ties) could not give p < alpha, else kNoChange.
PerfChange ComparePerf(const std::string& name, const std::vector<double>& base, const std::vector<double>& now,
                       const PerfOptions& options);

// The smallest two-sided p the exact U test can give with n1 and n2 untied samples:
// 2 / C(n1+n2, n1) (ties or larger samples take the asymptotic test, whose smallest is higher).
double SmallestPossibleP(size_t n1, size_t n2);

// The performance table and, per compared row, a chart of its samples, base against new
// (inline SVG), as HTML for compare.html; `unit` names the samples' unit ("ns", "s").
std::string PerfSectionHtml(const std::string& title, const std::vector<PerfChange>& changes, const std::string& unit,
                            const PerfOptions& options);

}  // namespace grain
