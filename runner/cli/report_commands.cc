// `grain report` (a study's HTML report) and `grain compare` (two studies' metrics, for CI).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "formats/benchmark_results.h"
#include "reports/compare.h"
#include "reports/report.h"
#include "runner/cli/commands.h"

namespace grain {

namespace fs = std::filesystem;

Command AddReportCommand(CLI::App* app) {
  auto folder = std::make_shared<std::string>();
  CLI::App* report = app->add_subcommand("report", "write STUDY_DIR/report.html from a study's run");
  report->add_option("study", *folder, "a study folder, out/studies/<name>")->required();
  return {report, [folder] {
            WriteStudyReport(*folder, DefaultWebAssets());
            std::cout << (std::filesystem::path(*folder) / "report.html").string() << std::endl;
            return 0;
          }};
}

namespace {

struct CompareFlags {
  std::string base, now, tolerance, out;
  PerfOptions perf;
  std::string perf_time = "real", timings = "verdict";
  bool timings_given = false;
};

// A new or empty folder, or one holding only an earlier compare.html (which is replaced):
// compare writes into nothing else, as train, evaluate and plan do not.
void RequireCompareOut(const std::string& out) {
  std::error_code error;
  const fs::file_status status = fs::status(out, error);
  if (error && error != std::errc::no_such_file_or_directory) {
    throw UserError("--out " + out + ": " + error.message());
  }
  if (!fs::exists(status)) return;
  if (!fs::is_directory(status)) throw UserError("--out " + out + ": is a file; give a folder for compare.html");
  for (const fs::directory_entry& entry : fs::directory_iterator(out, error)) {
    if (entry.path().filename() != "compare.html") {
      throw UserError("--out " + out + ": holds other files (" + entry.path().filename().string() +
                      "); give a new folder, or one holding only an earlier compare.html");
    }
  }
  if (error) throw UserError("--out " + out + ": cannot be read: " + error.message());
}

// The performance options, checked: p's threshold within (0, 1), a minimum effect >= 0.
PerfOptions CheckedPerfOptions(const CompareFlags& f) {
  PerfOptions perf = f.perf;
  if (!(perf.alpha > 0 && perf.alpha < 1)) {
    char value[32];
    std::snprintf(value, sizeof value, "%g", perf.alpha);
    throw UserError(std::string("--perf-alpha ") + value + ": must lie between 0 and 1 (default 0.01)");
  }
  if (!(perf.min_effect >= 0) || !std::isfinite(perf.min_effect)) {
    throw UserError("--perf-min-effect must be a finite relative change >= 0 (0.05 = 5 %; default 0.05)");
  }
  if (f.perf_time != "real" && f.perf_time != "cpu") {
    throw UserError("--perf-time " + f.perf_time + ": must be real (wall time, the default) or cpu");
  }
  perf.cpu_time = f.perf_time == "cpu";
  if (f.timings != "verdict" && f.timings != "information") {
    throw UserError("--timings " + f.timings +
                    ": must be verdict (the default: slower fails where both studies ran on one machine) or "
                    "information");
  }
  perf.timings_information = f.timings == "information";
  return perf;
}

void PrintSlower(const Comparison& result) {
  for (const PerfChange& c : result.timings) {
    if (c.verdict != PerfVerdict::kSlower || c.information) continue;
    char line[160];
    std::snprintf(line, sizeof line, "%+.1f %% [%+.1f, %+.1f], p = %.2g", 100 * c.relative, 100 * c.interval.low,
                  100 * c.interval.high, c.p);
    std::cout << "slower: " << c.name << " " << line << std::endl;
  }
}

int RunCompareCommand(const CompareFlags& f) {
  RequireCompareOut(f.out);
  const PerfOptions perf = CheckedPerfOptions(f);
  const std::string page = (std::filesystem::path(f.out) / "compare.html").string();
  const bool bench_base = IsBenchmarkOutput(f.base), bench_now = IsBenchmarkOutput(f.now);
  if (bench_base != bench_now) {
    throw UserError((bench_base ? f.now : f.base) + ": not benchmark results like " + (bench_base ? f.base : f.now) +
                    " (compare two studies, or two benchmark results: Google Benchmark's JSON files or folders of "
                    "them)");
  }
  if (bench_base) {
    if (!f.tolerance.empty()) throw UserError("--tolerance is for studies' metrics, not benchmark results");
    if (f.timings_given) {
      throw UserError("--timings is for studies' timings, not benchmark results (a benchmark's verdict is its own)");
    }
    const Comparison result = CompareBenchmarks(f.base, f.now, f.out, perf);
    int changed = 0;
    for (const PerfChange& c : result.timings) changed += c.verdict == PerfVerdict::kFaster;
    std::cout << result.timings.size() << " benchmarks, " << result.slower.size() << " slower, " << changed
              << " faster, " << result.failed.size() << " failed; " << page << std::endl;
    PrintSlower(result);
    for (const std::string& name : result.failed) std::cout << "failed: " << name << std::endl;
    return result.slower.empty() && result.failed.empty() ? 0 : 1;
  }
  const std::map<std::string, double> tolerances =
      f.tolerance.empty() ? std::map<std::string, double>{} : ReadTolerances(f.tolerance);
  const Comparison result = CompareStudies(f.base, f.now, tolerances, f.out, f.tolerance, perf);
  int changed = 0;
  for (const MetricChange& m : result.metrics) changed += m.relative != 0 || m.missing;
  std::cout << result.metrics.size() << " metrics, " << changed << " changed, " << result.regressions.size()
            << " worse than their tolerance; " << result.timings.size() << " timings, " << result.slower.size()
            << " slower; " << page << std::endl;
  for (const std::string& name : result.regressions) std::cout << "regression: " << name << std::endl;
  PrintSlower(result);
  return result.regressions.empty() && result.slower.empty() ? 0 : 1;
}

}  // namespace

Command AddCompareCommand(CLI::App* app) {
  auto f = std::make_shared<CompareFlags>();
  CLI::App* compare = app->add_subcommand(
      "compare", "compare two studies' metrics and timings, or two benchmark results; exit 1 on a regression");
  compare->add_option("base", f->base, "the baseline study folder, or benchmark results (JSON file or folder)")
      ->required();
  compare->add_option("new", f->now, "the new study folder, or benchmark results")->required();
  compare->add_option("--tolerance", f->tolerance,
                      "YAML: metric name or leading '/'-separated segments -> relative tolerance (default 0.1)");
  compare->add_option("--out", f->out, "folder for compare.html")->required();
  compare->add_option("--perf-alpha", f->perf.alpha,
                      "a timing is slower or faster only with a Mann-Whitney p below this (default 0.01)");
  compare->add_option("--perf-min-effect", f->perf.min_effect,
                      "... and a change of its median past this relative amount (default 0.05)");
  compare->add_option("--perf-time", f->perf_time, "benchmarks' time to compare: real (wall, default) or cpu");
  compare
      ->add_option("--timings", f->timings,
                   "studies' timings: verdict (default; where both ran on one machine) or information")
      ->each([f](const std::string&) { f->timings_given = true; });
  // Errors as every command's (runner/cli/main.cc): exit 2 for bad input, 3 for a fault of
  // grain's, never 1, which CI reads as "a metric regressed".
  return {compare, [f] { return RunCompareCommand(*f); }};
}

}  // namespace grain
