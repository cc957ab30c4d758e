#pragma once
// Run-to-run comparison for CI (issue 6): the metrics of two studies side by side, the
// change and its direction, each judged against a tolerance, and the two sets of images.
#include <map>
#include <string>
#include <vector>

namespace grain {

struct MetricChange {
  std::string name;  // e.g. "evaluate/base/test/mean_sinkhorn"
  double base = 0, now = 0;
  double relative = 0;  // (now - base) / |base| (lower is better for every metric here)
  double tolerance = 0;
  bool worse = false;    // worse than the tolerance allows
  bool missing = false;  // in one study only
};

struct Comparison {
  std::vector<MetricChange> metrics;
  std::vector<std::string> regressions;  // names of the metrics worse than their tolerance
};

// Per-metric relative tolerances: the longest key that is a metric's name or its leading
// '/'-separated segments wins (ToleranceOf); "default" applies otherwise (10 % unless given). Read from a YAML or
// JSON mapping of name -> tolerance. Throws UserError for a bad file.
std::map<std::string, double> ReadTolerances(const std::string& path);

// The tolerance of metric `name`: that of the longest key equal to the name or to its first
// '/'-separated segments ("evaluate/K=1" covers "evaluate/K=1/test/mean_sinkhorn", not
// "evaluate/K=10/test/mean_sinkhorn"), else "default", else 10 %.
double ToleranceOf(const std::string& name, const std::map<std::string, double>& tolerances);

// Compares the studies' metrics (lower is better: Sinkhorn divergences, W2, diverged
// rollouts; a change within 1e-12 absolute is no change) and writes
// `out`/compare.html. Throws UserError for a folder that is not a study, or a tolerance key
// (of the file `tolerance_file`, named in the message) that covers no metric of either study.
Comparison CompareStudies(const std::string& base, const std::string& now,
                          const std::map<std::string, double>& tolerances, const std::string& out,
                          const std::string& tolerance_file = "--tolerance");

}  // namespace grain
