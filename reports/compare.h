#pragma once
// Run-to-run comparison for CI (issue 6): the metrics of two studies side by side, the
// change and its direction, each judged against a tolerance, and the two sets of images;
// their timings, and benchmark results, compared with statistics (issue 27, perf_compare.h).
#include <map>
#include <string>
#include <vector>

#include "reports/perf_compare.h"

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
  std::vector<PerfChange> timings;       // benchmarks, or the studies' timings
  std::vector<std::string> slower;       // names of the timings with the verdict "slower"
  std::vector<std::string> failed;       // benchmarks that failed in the new results only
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
// The studies' timings are compared too (StudyTimings): each with a verdict where both
// studies' samples of it ran on one CPU with one thread count, as information otherwise.
Comparison CompareStudies(const std::string& base, const std::string& now,
                          const std::map<std::string, double>& tolerances, const std::string& out,
                          const std::string& tolerance_file = "--tolerance", const PerfOptions& perf = PerfOptions());

// Two benchmark results (Google Benchmark's JSON, a file or a folder of files:
// formats/benchmark_results.h), matched by benchmark name: every benchmark's verdict, and
// `out`/compare.html. A benchmark on one side only is listed, not an error; one that reported
// an error in the new results is "failed", and in `failed` where the base ran it cleanly.
Comparison CompareBenchmarks(const std::string& base, const std::string& now, const std::string& out,
                             const PerfOptions& perf = PerfOptions());

// The per-step timings a study's summaries hold, as samples per name: the MPM's seconds per
// frame per simulated trajectory ("simulate/seconds_per_frame"), the GNS's seconds per step
// per rollout of each model ("evaluate/<model>/gns_seconds_per_step"), the seconds per
// training step of the sweep's models ("train/seconds_per_step") and per planner rollout
// of the plans ("plan/seconds_per_rollout"); and per name, the machines its samples ran on
// (the CPU and threads of their jobs' provenance, each once).
struct StudyTimings {
  std::map<std::string, std::vector<double>> samples;
  std::map<std::string, std::vector<std::string>> machines;
};
StudyTimings CollectStudyTimings(const std::string& study);

}  // namespace grain
