// `grain report` (a study's HTML report) and `grain compare` (two studies' metrics, for CI).
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include <CLI/CLI.hpp>

#include "common/error.h"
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

int RunCompareCommand(const CompareFlags& f) {
  RequireCompareOut(f.out);
  const std::map<std::string, double> tolerances =
      f.tolerance.empty() ? std::map<std::string, double>{} : ReadTolerances(f.tolerance);
  const Comparison result = CompareStudies(f.base, f.now, tolerances, f.out, f.tolerance);
  int changed = 0;
  for (const MetricChange& m : result.metrics) changed += m.relative != 0 || m.missing;
  std::cout << result.metrics.size() << " metrics, " << changed << " changed, " << result.regressions.size()
            << " worse than their tolerance; " << (std::filesystem::path(f.out) / "compare.html").string() << std::endl;
  for (const std::string& name : result.regressions) std::cout << "regression: " << name << std::endl;
  return result.regressions.empty() ? 0 : 1;
}

}  // namespace

Command AddCompareCommand(CLI::App* app) {
  auto f = std::make_shared<CompareFlags>();
  CLI::App* compare = app->add_subcommand("compare", "compare two studies' metrics; exit 1 on a regression");
  compare->add_option("base", f->base, "the baseline study folder")->required();
  compare->add_option("new", f->now, "the new study folder")->required();
  compare->add_option("--tolerance", f->tolerance,
                      "YAML: metric name or leading '/'-separated segments -> relative tolerance (default 0.1)");
  compare->add_option("--out", f->out, "folder for compare.html")->required();
  // Errors as every command's (runner/cli/main.cc): exit 2 for bad input, 3 for a fault of
  // grain's, never 1, which CI reads as "a metric regressed".
  return {compare, [f] { return RunCompareCommand(*f); }};
}

}  // namespace grain
