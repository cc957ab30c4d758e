#include "reports/compare.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "tests/test_util.h"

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

// A tolerance file read strictly: what would otherwise loosen the gate without a word (a
// second value for a key, a second document, a tolerance that is no number) is refused by
// name.
TEST(ReadTolerancesTest, ADuplicateKeyASecondDocumentOrABadValueIsRefusedNamingTheFileAndKey) {
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("grain_tolerances_" + std::to_string(::getpid()));
  std::filesystem::create_directories(folder);
  const auto refused = [&](const std::string& text, const std::string& expected) {
    const std::string path = (folder / "t.yaml").string();
    std::ofstream(path) << text;
    try {
      ReadTolerances(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  };
  refused("default: 0.5\ndefault: 0.01\n", "key 'default' is given twice");
  refused("default: 0.01\n---\ndefault: 0.5\n", "holds 2 YAML documents");
  refused("default: -1\n", "must be a finite number >= 0");
  refused("default: .inf\n", "must be a finite number >= 0");
  refused("default: [1]\n", "must be a finite number >= 0");
  refused("- 1\n", "must be a mapping");
  std::ofstream((folder / "good.yaml").string()) << "default: 0.05\nevaluate/base: 0.2\n";
  const std::map<std::string, double> good = ReadTolerances((folder / "good.yaml").string());
  EXPECT_DOUBLE_EQ(good.at("evaluate/base"), 0.2);
  try {
    ReadTolerances(folder.string());
    ADD_FAILURE() << "a folder was read";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder, not a --tolerance file"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(folder);
}

// --- Performance (issue 27) ---

namespace fs = std::filesystem;

fs::path TempFolder(const std::string& name) {
  const fs::path folder = fs::temp_directory_path() / ("grain_perf_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(folder);
  fs::create_directories(folder);
  return folder;
}

// Google Benchmark's JSON with one repetition per benchmark: name -> real time (us).
void WriteBenchmarkFile(const fs::path& file, const std::vector<std::pair<std::string, double>>& runs) {
  nlohmann::json root = {{"context", {{"host_name", "test"}, {"executable", "grain_bench"}}}};
  root["benchmarks"] = nlohmann::json::array();
  for (const auto& [name, us] : runs) {
    root["benchmarks"].push_back({{"name", name},
                                  {"run_name", name},
                                  {"run_type", "iteration"},
                                  {"repetitions", 1},
                                  {"threads", 1},
                                  {"iterations", 100},
                                  {"real_time", us},
                                  {"cpu_time", us},
                                  {"time_unit", "us"}});
  }
  std::ofstream(file) << root.dump(1);
}

TEST(CompareBenchmarksTest, EachBenchmarksVerdictFollowsItsSamplesAndOneSidedOnesAreListed) {
  const fs::path folder = TempFolder("verdicts");
  fs::create_directories(folder / "base");
  fs::create_directories(folder / "new");
  // 10 repetitions, one file each, as scripts/perf_gate.sh writes them: "slow" 30 % slower,
  // "fast" twice as fast, "same" shifted by far less than its spread, "tiny" 3 % slower
  // with little spread (p is small, the change below the 5 % minimum).
  for (int i = 0; i < 10; ++i) {
    const double jitter = (i * 7 % 10) - 4.5;
    WriteBenchmarkFile(folder / "base" / (std::to_string(i) + ".json"), {{"slow", 100 + jitter},
                                                                         {"fast", 100 + jitter},
                                                                         {"same", 100 + 4 * jitter},
                                                                         {"tiny", 100 + 0.1 * jitter},
                                                                         {"gone", 50}});
    WriteBenchmarkFile(folder / "new" / (std::to_string(i) + ".json"), {{"slow", 130 + jitter},
                                                                        {"fast", 50 + jitter},
                                                                        {"same", 101 - 4 * jitter},
                                                                        {"tiny", 103 + 0.1 * jitter},
                                                                        {"added", 60}});
  }
  const Comparison c =
      CompareBenchmarks((folder / "base").string(), (folder / "new").string(), (folder / "out").string());
  std::map<std::string, PerfChange> by_name;
  for (const PerfChange& change : c.timings) by_name[change.name] = change;
  ASSERT_EQ(by_name.size(), 6u);
  EXPECT_EQ(by_name["slow"].verdict, PerfVerdict::kSlower);
  EXPECT_NEAR(by_name["slow"].relative, 0.30, 0.01);
  EXPECT_LT(by_name["slow"].interval.low, 0.30);
  EXPECT_GT(by_name["slow"].interval.high, 0.30);
  EXPECT_EQ(by_name["fast"].verdict, PerfVerdict::kFaster);
  EXPECT_EQ(by_name["same"].verdict, PerfVerdict::kNoChange);
  EXPECT_EQ(by_name["tiny"].verdict, PerfVerdict::kNoChange);
  EXPECT_LT(by_name["tiny"].p, 0.01);
  EXPECT_EQ(by_name["gone"].verdict, PerfVerdict::kOneSideOnly);
  EXPECT_EQ(by_name["added"].verdict, PerfVerdict::kOneSideOnly);
  EXPECT_EQ(c.slower, std::vector<std::string>{"slow"});
  const std::string html = testing::ReadText((folder / "out" / "compare.html").string());
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("in the base results only"), std::string::npos);
  fs::remove_all(folder);
}

TEST(CompareBenchmarksTest, ThreeSamplesASideGiveNoVerdictBecauseNoPBelowTheThresholdIsPossible) {
  EXPECT_NEAR(SmallestPossibleP(3, 3), 0.1, 1e-12);  // 2 / C(6, 3)
  const PerfChange c = ComparePerf("x", {1, 1.01, 1.02}, {2, 2.01, 2.02}, PerfOptions());
  EXPECT_EQ(c.verdict, PerfVerdict::kTooFewSamples);
  EXPECT_NEAR(c.p, 0.1, 1e-12);
  PerfOptions loose;
  loose.alpha = 0.2;
  EXPECT_EQ(ComparePerf("x", {1, 1.01, 1.02}, {2, 2.01, 2.02}, loose).verdict, PerfVerdict::kSlower);
}

// With a tie the test is asymptotic, whose smallest p is higher than the exact one's: five
// separated values a side with one tie cannot reach p < 0.01 (scipy: p = 0.0119), so there
// is no verdict rather than "no change".
TEST(CompareBenchmarksTest, TiedSamplesTooFewForTheAsymptoticTestGiveTooFewSamples) {
  const std::vector<double> tied = {1, 2, 3, 4, 4}, apart = {5, 6, 7, 8, 9};
  const stats::UTest t = stats::MannWhitneyU(tied, apart);
  EXPECT_FALSE(t.exact);
  EXPECT_NEAR(t.p, 0.011925, 1e-5);
  EXPECT_DOUBLE_EQ(t.smallest_p, t.p) << "fully separated samples are the most extreme ordering";
  EXPECT_EQ(ComparePerf("x", tied, apart, PerfOptions()).verdict, PerfVerdict::kTooFewSamples);
  const stats::UTest untied = stats::MannWhitneyU({1, 2, 3, 4, 4.5}, apart);
  EXPECT_TRUE(untied.exact);
  EXPECT_DOUBLE_EQ(untied.smallest_p, untied.p);
  EXPECT_EQ(ComparePerf("x", {1, 2, 3, 4, 4.5}, apart, PerfOptions()).verdict, PerfVerdict::kSlower);
}

// A benchmark that reports an error in the new build fails the comparison where the base
// ran it cleanly; one that failed on both sides is listed as failed, not counted against
// the change.
TEST(CompareBenchmarksTest, ABenchmarkThatFailsInTheNewResultsOnlyIsAFailureOfTheComparison) {
  const fs::path folder = TempFolder("failed");
  const auto write = [](const fs::path& file, bool broken, bool also_broken) {
    nlohmann::json root;
    root["benchmarks"] = nlohmann::json::array();
    for (int i = 0; i < 6; ++i) {
      nlohmann::json ok = {{"name", "ok"},        {"run_type", "iteration"}, {"iterations", 10},
                           {"real_time", 10 + i}, {"cpu_time", 10},          {"time_unit", "ns"}};
      root["benchmarks"].push_back(ok);
      nlohmann::json b = ok, c = ok;
      b["name"] = "broken";
      c["name"] = "always";
      if (broken) b["error_occurred"] = true, b["error_message"] = "no bf16 here";
      if (also_broken) c["error_occurred"] = true, c["error_message"] = "never ran";
      root["benchmarks"].push_back(b);
      root["benchmarks"].push_back(c);
    }
    std::ofstream(file) << root.dump();
  };
  write(folder / "base.json", false, true);
  write(folder / "new.json", true, true);
  const Comparison c =
      CompareBenchmarks((folder / "base.json").string(), (folder / "new.json").string(), (folder / "out").string());
  std::map<std::string, PerfChange> by_name;
  for (const PerfChange& change : c.timings) by_name[change.name] = change;
  EXPECT_EQ(by_name["broken"].verdict, PerfVerdict::kFailed);
  EXPECT_NE(by_name["broken"].note.find("failed in the new results: no bf16 here"), std::string::npos);
  EXPECT_EQ(by_name["always"].verdict, PerfVerdict::kFailed);
  EXPECT_EQ(by_name["ok"].verdict, PerfVerdict::kNoChange);
  EXPECT_EQ(c.failed, std::vector<std::string>{"broken"});
  EXPECT_NE(testing::ReadText((folder / "out" / "compare.html").string()).find("0 of 3 benchmark(s) slower, 1 failed"),
            std::string::npos);
  fs::remove_all(folder);
}

// CPU time can be 0 (a benchmark that waits): no relative change, no verdict, no abort.
TEST(CompareBenchmarksTest, ABaseTimeOfZeroGivesNoRelativeChangeAndNoVerdict) {
  const PerfChange c = ComparePerf("x", {0, 0, 0, 1e-9, 0, 0}, {1, 1, 1, 1, 1, 1}, PerfOptions());
  EXPECT_EQ(c.verdict, PerfVerdict::kNoChange);
  EXPECT_EQ(c.relative, 0.0);
  EXPECT_NE(c.note.find("base time of 0"), std::string::npos);
}

TEST(CompareBenchmarksTest, AFileOfAggregatesOnlyOrNotBenchmarkOutputIsRefusedNamingIt) {
  const fs::path folder = TempFolder("refused");
  const fs::path aggregates = folder / "aggregates.json";
  std::ofstream(aggregates) << R"({"benchmarks": [{"name": "x_median", "run_name": "x", "run_type": "aggregate",
    "aggregate_name": "median", "real_time": 1, "cpu_time": 1, "time_unit": "ns"}]})";
  const fs::path other = folder / "other.json";
  std::ofstream(other) << R"({"stage": "train"})";
  for (const auto& [file, expected] :
       {std::pair{aggregates, "--benchmark_report_aggregates_only"}, std::pair{other, "no 'benchmarks' key"}}) {
    try {
      CompareBenchmarks(file.string(), file.string(), (folder / "out").string());
      ADD_FAILURE() << "accepted " << file;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  fs::remove_all(folder);
}

// Issue 37: benchmark results read strictly. One name given to two families (their
// repetitions would pool), a run of no iterations, a run without a time unit (taken as ns it
// would be off by 1,000), an empty name, and one benchmark run on 1 thread in the base and 2
// in the new results: each refused naming the file and the benchmark or key.
TEST(CompareBenchmarksTest, PooledFamiliesZeroIterationsAMissingUnitAnEmptyNameOrOtherThreadCountsAreRefused) {
  const fs::path folder = TempFolder("strict");
  const auto run = [](const std::string& name, nlohmann::json extra) {
    nlohmann::json r = {{"name", name},      {"run_name", name}, {"run_type", "iteration"},
                        {"family_index", 0}, {"iterations", 10}, {"threads", 1},
                        {"real_time", 5.0},  {"cpu_time", 5.0},  {"time_unit", "us"}};
    for (const auto& [key, value] : extra.items()) {
      if (value.is_null()) {
        r.erase(key);
      } else {
        r[key] = value;
      }
    }
    return r;
  };
  const auto file = [&folder](const std::string& name, const std::vector<nlohmann::json>& runs) {
    std::ofstream(folder / name) << nlohmann::json{{"benchmarks", runs}}.dump();
    return (folder / name).string();
  };
  const std::string good = file("good.json", {run("BM_x", {}), run("BM_x", {})});
  const std::vector<std::pair<std::string, std::string>> cases = {
      {file("families.json", {run("BM_x", {}), run("BM_x", {{"family_index", 1}})}), "is the name of two benchmarks"},
      {file("iterations.json", {run("BM_x", {{"iterations", 0}})}), "iterations"},
      {file("unit.json", {run("BM_x", {{"time_unit", nullptr}})}), "time_unit"},
      {file("empty.json", {run("", {})}), "not empty"},
      {file("threads.json", {run("BM_x", {{"threads", 2}}), run("BM_x", {{"threads", 2}})}),
       "ran on 2 threads, and on 1"},
  };
  for (const auto& [path, expected] : cases) {
    try {
      CompareBenchmarks(good, path, (folder / "out").string());
      ADD_FAILURE() << "accepted " << path;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  fs::remove_all(folder);
}

// grain_bench's metrics benchmarks set a counter named "threads", which Google Benchmark
// writes after its own key as 1.0: the file is read (JSON keeps the last value).
TEST(CompareBenchmarksTest, ABenchmarksOwnThreadsCounterWrittenAsAFloatIsRead) {
  const fs::path folder = TempFolder("threads");
  std::string runs;
  for (int i = 0; i < 5; ++i) {
    runs += std::string(i ? "," : "") +
            R"({"name": "x", "run_name": "x", "run_type": "iteration", "threads": 1, "iterations": 10,
      "real_time": )" +
            std::to_string(10 + i) + R"(, "cpu_time": 10, "time_unit": "ms", "threads": 1.0e+00})";
  }
  std::ofstream(folder / "b.json") << R"({"benchmarks": [)" + runs + "]}";
  const Comparison c =
      CompareBenchmarks((folder / "b.json").string(), (folder / "b.json").string(), (folder / "out").string());
  ASSERT_EQ(c.timings.size(), 1u);
  EXPECT_EQ(c.timings[0].base.size(), 5u);
  EXPECT_DOUBLE_EQ(c.timings[0].median_base, 12e6);  // ns
  // A file against itself: every value tied with its copy, too few for the asymptotic test.
  EXPECT_EQ(c.timings[0].verdict, PerfVerdict::kTooFewSamples);
  fs::remove_all(folder);
}

// The committed smoke study's summaries hold every kind of timing; compared with itself, on
// one machine, nothing is slower, and as information nothing has a verdict.
TEST(StudyTimingsTest, TheSmokeStudyHasEveryTimingAndComparedWithItselfNothingIsSlower) {
  const std::string smoke = std::string(GRAIN_SOURCE_DIR) + "/results/smoke/studies/smoke";
  const StudyTimings t = CollectStudyTimings(smoke);
  for (const char* name : {"simulate/seconds_per_frame", "train/seconds_per_step", "plan/seconds_per_rollout",
                           "evaluate/base/gns_seconds_per_step"}) {
    ASSERT_TRUE(t.samples.count(name)) << name;
    for (double v : t.samples.at(name)) EXPECT_GT(v, 0) << name;
  }
  EXPECT_EQ(t.samples.at("simulate/seconds_per_frame").size(), 9u) << "one per simulated trajectory";
  for (const auto& [name, machines] : t.machines) EXPECT_EQ(machines.size(), 1u) << name;
  const fs::path folder = TempFolder("smoke");
  const Comparison c = CompareStudies(smoke, smoke, {}, (folder / "out").string());
  EXPECT_TRUE(c.slower.empty());
  for (const PerfChange& change : c.timings) {
    EXPECT_FALSE(change.information) << change.name;
    EXPECT_EQ(change.p, 1.0) << change.name;
  }
  PerfOptions information;
  information.timings_information = true;
  const Comparison shown = CompareStudies(smoke, smoke, {}, (folder / "out").string(), "--tolerance", information);
  for (const PerfChange& change : shown.timings) EXPECT_TRUE(change.information) << change.name;
  fs::remove_all(folder);
}

}  // namespace
}  // namespace grain
