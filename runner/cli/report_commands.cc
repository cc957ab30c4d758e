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

int RunCompareCommand(const CompareFlags& f) {
  const std::map<std::string, double> tolerances =
      f.tolerance.empty() ? std::map<std::string, double>{} : ReadTolerances(f.tolerance);
  const Comparison result = CompareStudies(f.base, f.now, tolerances, f.out);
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
  return {compare, [f] {
            try {
              return RunCompareCommand(*f);
            } catch (const UserError&) {
              throw;  // exit 2
            } catch (const std::exception& e) {
              // Not 1: CI reads 1 as "a metric regressed".
              std::cerr << "grain: internal error: " << e.what() << std::endl;
              return 3;
            }
          }};
}

}  // namespace grain
