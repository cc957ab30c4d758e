#pragma once
// Google Benchmark's JSON output (--benchmark_out=F --benchmark_out_format=json, or
// --benchmark_format=json) read as samples for `grain compare` (issue 27): every repetition
// of every benchmark, from one file or from a folder of them (one file per process, as
// scripts/perf_gate.sh runs each repetition alone), matched by run name.
#include <map>
#include <string>
#include <vector>

namespace grain {

struct BenchmarkSeries {
  std::vector<double> real_ns, cpu_ns;  // per repetition: time per iteration, nanoseconds
  int threads = 1;
  long long family = -1;     // Google Benchmark's family_index (-1: not written, before v1.6)
  std::string label, error;  // the last repetition's label; why it failed, when one did
};

struct BenchmarkResults {
  std::string path;                               // as given
  std::vector<std::string> files;                 // read, in name order
  std::map<std::string, BenchmarkSeries> series;  // run name -> repetitions
  std::vector<std::string> hosts, executables;    // the files' contexts, each once
};

// Whether `path` is benchmark output rather than a study folder: a .json file, or a folder
// without run.json holding a JSON file with a "benchmarks" key.
bool IsBenchmarkOutput(const std::string& path);

// Every repetition ("run_type": "iteration") of every benchmark in `path`. Throws UserError
// naming the file for one that is not Google Benchmark's JSON, holds no runs or aggregates only
// (--benchmark_report_aggregates_only keeps no repetitions to compare), disagrees with
// another on a benchmark's thread count, names two families alike, or has a run with an
// empty name, no time_unit or no iterations; and for a folder without .json files.
BenchmarkResults ReadBenchmarkResults(const std::string& path);

}  // namespace grain
