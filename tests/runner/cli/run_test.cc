// `grain run` end to end on tiny studies: caching, resumption after a kill, determinism,
// and bad study files.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "formats/dataset.h"
#include "formats/manifest.h"
#include "formats/npy.h"
#include "formats/records.h"
#include "formats/store.h"
#include "formats/summaries.h"
#include "metrics/sinkhorn.h"
#include "models/gns/bf16.h"
#include "models/gns/evaluate.h"
#include "tests/runner/study_util.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

const char* const kTiny = testing::kTinySmoke;

// Starts `command` in a shell of its own process group; returns its pid.
pid_t Spawn(const std::string& command) {
  const pid_t child = fork();
  if (child == 0) {
    setpgid(0, 0);
    execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return child;
}

// The complete jobs of a stage in the store under `out`: folders renamed into place (a
// temporary folder, named with a dot, holds its summary a moment before its manifest).
int CompleteJobs(const std::string& out, const std::string& stage) {
  int count = 0;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store" / stage, error)) {
    count += entry.path().filename().string()[0] != '.' && fs::exists(entry.path() / "summary.json");
  }
  return count;
}

// Kills `child` (SIGKILL) once the stage holds `jobs` complete jobs (or after 120 s);
// returns how many it held then.
int KillWhenComplete(pid_t child, const std::string& out, const std::string& stage, int jobs) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (CompleteJobs(out, stage) < jobs && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  return CompleteJobs(out, stage);
}

class RunTest : public testing::TempDirTest {
 protected:
  testing::Outcome Run(const std::string& arguments) const { return testing::RunGrain(arguments, Path("stderr.txt")); }
  std::string Study() const { return std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml"; }
};

// Every summary.json in `store`, as the stages' writers wrote it, read through its type and
// written again (formats/summaries.h): the same bytes. Returns the stages seen.
std::set<std::string> ExpectEverySummaryReadsBackToItsBytes(const fs::path& store) {
  std::set<std::string> stages;
  for (const auto& entry : fs::recursive_directory_iterator(store)) {
    if (entry.path().filename() != "summary.json") continue;
    const std::optional<StageSummary> summary = ReadStageSummary(entry.path().parent_path().string());
    if (!summary) {
      ADD_FAILURE() << entry.path() << " was not read";
      continue;
    }
    std::ifstream in(entry.path());
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    EXPECT_EQ(SummaryJson(*summary) + "\n", text) << entry.path();
    stages.insert(HeaderOf(*summary).stage);
  }
  return stages;
}

TEST_F(RunTest, ASecondRunOfTheSameStudyDoesNoWork) {
  const std::string out = Path("out");
  testing::Outcome first = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("simulate: 9 jobs, 0 already in the store, 9 ok"), std::string::npos) << first.err;
  EXPECT_EQ(
      ExpectEverySummaryReadsBackToItsBytes(fs::path(out) / "store"),
      (std::set<std::string>{"simulate", "dataset", "baseline", "train", "evaluate", "plan", "execute", "render"}));
  const auto read = [](const fs::path& path) {
    std::ifstream in(path);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  const std::string first_report = read(fs::path(out) / "studies/smoke/report.html");
  testing::Outcome second = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.err.find("simulate: 9 jobs, 9 already in the store, 0 ok"), std::string::npos) << second.err;
  EXPECT_NE(second.err.find("dataset: 1 jobs, 1 already in the store, 0 ok"), std::string::npos) << second.err;
  // The report is drawn from the stored jobs, not from the invocation: the same bytes, and
  // each job's compute time is the wall time its executor logged.
  EXPECT_FALSE(first_report.empty());
  EXPECT_TRUE(read(fs::path(out) / "studies/smoke/report.html") == first_report) << "the second run's report differs";
  // Where the coarse MPM beats the base GNS on a split, and only there, the report says so.
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  const auto baselines = nlohmann::json::parse(read(fs::path(run.baseline) / "summary.json"));
  const auto base = nlohmann::json::parse(read(fs::path(run.models[0].evaluate) / "summary.json"));
  for (const char* split : {"test", "valid"}) {
    const auto& coarse = baselines["baselines"]["mpm_coarse"]["splits"][split]["mean_sinkhorn"];
    const auto& gns = base["splits"][split]["mean_sinkhorn"];
    ASSERT_TRUE(coarse.is_number() && gns.is_number()) << split;
    const bool said =
        first_report.find(std::string("better than the base GNS on the ") + split + " split") != std::string::npos;
    EXPECT_EQ(said, coarse.get<double>() < gns.get<double>()) << split << ": " << coarse << " against " << gns;
  }
  const double dataset_seconds = StoredJobSeconds((fs::path(out) / "studies/smoke/dataset").string());
  EXPECT_TRUE(std::isfinite(dataset_seconds) && dataset_seconds >= 0) << dataset_seconds;
  // The dataset the study links to holds every split and the metadata.
  for (const char* file :
       {"train.h5", "valid.h5", "test.h5", "targets.h5", "metadata.json", "summary.json", "job.log"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / "studies/smoke/dataset" / file)) << file;
  }
  EXPECT_EQ(ReadSplit((fs::path(out) / "studies/smoke/dataset/train.h5").string()).size(), 6u);
  // Changing only the dataset's split sizes reuses every simulation it shares.
  testing::Outcome third = Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set dataset.targets=2");
  ASSERT_EQ(third.exit_code, 0) << third.err;
  EXPECT_NE(third.err.find("simulate: 10 jobs, 9 already in the store, 1 ok"), std::string::npos) << third.err;
}

// The "N ok" of a stage's summary line.
int OkCount(const std::string& err, const std::string& stage) {
  const std::regex line(stage + R"(: \d+ jobs, \d+ already in the store, (\d+) ok)");
  std::smatch match;
  return std::regex_search(err, match, line) ? std::stoi(match[1]) : -1;
}

// Two runs of one study on one store at once: each job is claimed by one of them (an flock
// per job), so between them every job is done exactly once, and both finish with the whole
// study stored.
TEST_F(RunTest, TwoRunsOnOneStoreAtOnceDoEachJobOnceAndBothComplete) {
  const std::string out = Path("out");
  const std::string command =
      std::string(GRAIN_EXECUTABLE) + " --threads 1 run " + Study() + " --out " + out + " --jobs 1" + kTiny;
  std::vector<pid_t> children;
  for (int k = 0; k < 2; ++k) {
    children.push_back(Spawn(command + " >/dev/null 2>" + Path("err" + std::to_string(k) + ".txt")));
    ASSERT_GE(children.back(), 0);
  }
  for (pid_t child : children) {
    int status = 0;
    waitpid(child, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  }
  const std::string first = testing::ReadText(Path("err0.txt")), second = testing::ReadText(Path("err1.txt"));
  for (const auto& [stage, jobs] : {std::pair{"simulate", 9}, std::pair{"dataset", 1}, std::pair{"train", 3},
                                    std::pair{"evaluate", 3}, std::pair{"plan", 1}, std::pair{"execute", 1}}) {
    EXPECT_EQ(OkCount(first, stage) + OkCount(second, stage), jobs) << stage << "\n" << first << "\n" << second;
  }
  const testing::Outcome third = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(third.exit_code, 0) << third.err;
  for (const char* stage : {"simulate", "dataset", "baseline", "train", "evaluate", "plan", "execute", "render"}) {
    EXPECT_EQ(OkCount(third.err, stage), 0) << stage << ": " << third.err;
  }
}

// Of two runs on one store, the one killed in a train job (and not yet reaped by its parent:
// its pid is still found) leaves its saved state, which the other run takes up when it claims
// the job, rather than training from step 0 beside the dead folder.
TEST_F(RunTest, WhenOneOfTwoRunsIsKilledInATrainJobTheOtherResumesItFromItsSavedState) {
  const std::string out = Path("out");
  const std::string command = std::string(GRAIN_EXECUTABLE) + " --threads 1 run " + Study() + " --out " + out +
                              " --jobs 1" + kTiny +
                              " --set sweep.base.train.steps=1000 --set sweep.base.train.checkpoint_every=20";
  const pid_t killed = Spawn(command + " >/dev/null 2>&1");
  ASSERT_GE(killed, 0);
  const std::string log = testing::WaitForRunningLog(out, "train", "saved the training state at step");
  ASSERT_FALSE(log.empty()) << "the first run saved no training state";
  kill(killed, SIGKILL);  // not reaped until the other run is done: a zombie, as under a busy parent
  const testing::Outcome survivor = Run(command.substr(std::string(GRAIN_EXECUTABLE).size() + 1));
  waitpid(killed, nullptr, 0);
  ASSERT_EQ(survivor.exit_code, 0) << survivor.err;
  int resumed = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store/train")) {
    const std::string name = entry.path().filename().string();
    EXPECT_NE(name.rfind(".tmp-", 0), 0u) << "a temporary folder is left: " << name;
    resumed += testing::ReadText((entry.path() / "job.log").string()).find("resumed from the training state at step") !=
               std::string::npos;
  }
  EXPECT_EQ(resumed, 1) << "the killed run's train job was not resumed from its state";
}

// A run killed during its stages with new --set values leaves the last finished run's
// config and record together (the config was rewritten first, and the report showed old
// results under it); a config that is not the record's is refused by the report.
TEST_F(RunTest, AKilledRunLeavesTheFinishedRunsConfigAndAReportRefusesAConfigItsResultsDidNotComeFrom) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const fs::path folder = fs::path(out) / "studies/smoke";
  const std::string config = testing::ReadText((folder / "study.yaml").string());
  const std::string report = testing::ReadText((folder / "report.html").string());
  const pid_t child = Spawn(std::string(GRAIN_EXECUTABLE) + " --threads 1 run " + Study() + " --out " + out +
                            " --jobs 1 --set simulator.frames=300 >/dev/null 2>&1");
  ASSERT_GE(child, 0);
  const int simulated = KillWhenComplete(child, out, "simulate", 10);
  ASSERT_GE(simulated, 10) << "the second run never got going";
  EXPECT_EQ(testing::ReadText((folder / "study.yaml").string()), config);
  // Status counts the killed run's jobs, and says that it is not the finished run's config.
  const testing::Outcome status = Run("status " + folder.string());
  EXPECT_NE(status.out.find("it has not finished (killed, or still running)"), std::string::npos) << status.out;
  ASSERT_EQ(Run("report " + folder.string()).exit_code, 0);
  EXPECT_EQ(testing::ReadText((folder / "report.html").string()), report);
  std::ofstream(folder / "study.yaml", std::ios::app) << "# another run's config\n";
  const testing::Outcome mixed = Run("report " + folder.string());
  EXPECT_EQ(mixed.exit_code, 2) << mixed.err;
  EXPECT_NE(mixed.err.find("study.yaml: is not the config run.json's results came from"), std::string::npos)
      << mixed.err;
  EXPECT_EQ(testing::ReadText((folder / "report.html").string()), report);
}

TEST_F(RunTest, TheSameSeedGivesIdenticalFilesAndAnotherSeedOtherTrajectories) {
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + Path("a") + kTiny).exit_code, 0);
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + Path("b") + kTiny).exit_code, 0);
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + Path("c") + kTiny + " --set dataset.seed=2").exit_code, 0);
  const auto bytes = [](const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const fs::path a = fs::path(Path("a")) / "studies/smoke/dataset/train.h5";
  const fs::path b = fs::path(Path("b")) / "studies/smoke/dataset/train.h5";
  const fs::path c = fs::path(Path("c")) / "studies/smoke/dataset/train.h5";
  EXPECT_EQ(bytes(a), bytes(b));
  const auto first = ReadSplit(a.string()), other = ReadSplit(c.string());
  EXPECT_NE(first[1].cup_pose, other[1].cup_pose);
}

TEST_F(RunTest, AStageKilledHalfWayIsRedoneAndNeverTakenAsComplete) {
  const std::string out = Path("out");
  // Long enough jobs (300 frames each) that the kill lands in the middle of the stage.
  const std::string command = std::string(GRAIN_EXECUTABLE) + " --threads 1 run " + Study() + " --out " + out +
                              " --jobs 1 --set simulator.frames=300 >/dev/null 2>&1";
  const pid_t child = Spawn(command);
  ASSERT_GE(child, 0);
  const int before = KillWhenComplete(child, out, "simulate", 2);
  ASSERT_GE(before, 2);
  ASSERT_LT(before, 9) << "the stage finished before the kill";
  // Complete folders all have their summary; the half-written one is a temporary folder.
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store/simulate")) {
    const std::string name = entry.path().filename().string();
    if (name[0] != '.') {  // temporary folders and job locks start with a dot
      EXPECT_TRUE(fs::exists(entry.path() / "summary.json")) << name;
    }
  }
  const testing::Outcome resumed = Run("--threads 1 run " + Study() + " --out " + out +
                                       " --set simulator.frames=300 --set sweep.base.train.steps=20");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("simulate: 9 jobs, " + std::to_string(before) + " already in the store, " +
                             std::to_string(9 - before) + " ok"),
            std::string::npos)
      << resumed.err;
}

TEST_F(RunTest, BadStudyFilesStopBeforeAnyWorkNamingTheKey) {
  const auto study = [&](const std::string& text) {
    std::ofstream(Path("study.yaml")) << text;
    return Path("study.yaml");
  };
  const struct {
    std::string text, expected;
  } cases[] = {
      {"name: x\nsimulator: {dxx: 0.01}\n", "unknown key 'simulator.dxx'"},
      {"name: x\nsimulator: {frames: many}\n", "'simulator.frames' expects an integer, got 'many'"},
      {"name: x\nsimulator: {dx: -0.01}\n", "'simulator.dx' must be > 0"},
      {"name: x\nsimulator: {fill_height: 0.0001}\n", "gives no sand particles"},
      {"name: x\nscene: {cup: {outer_diameter: 0.3}}\n", "cup.outer_diameter"},
  };
  for (const auto& c : cases) {
    const testing::Outcome outcome = Run("run " + study(c.text) + " --out " + Path("out"));
    EXPECT_EQ(outcome.exit_code, 2) << c.text << outcome.err;
    EXPECT_NE(outcome.err.find(c.expected), std::string::npos) << c.text << outcome.err;
    EXPECT_FALSE(fs::exists(Path("out"))) << "work started for " << c.text;
  }
  const testing::Outcome unknown_stage = Run("run " + Study() + " --out " + Path("out") + " --force report");
  EXPECT_EQ(unknown_stage.exit_code, 2);
  EXPECT_NE(unknown_stage.err.find("valid stages: simulate, dataset, baseline, train, evaluate, plan, execute, render"),
            std::string::npos)
      << unknown_stage.err;
  // A sweep axis naming a key the model does not have.
  const testing::Outcome axis = Run("run " + Study() + " --out " + Path("out") + " --set sweep.axes.model.Kx=[1]");
  EXPECT_EQ(axis.exit_code, 2);
  EXPECT_NE(axis.err.find("unknown key 'model.Kx' (did you mean 'model.K'?)"), std::string::npos) << axis.err;
  EXPECT_FALSE(fs::exists(Path("out")));
}

TEST_F(RunTest, ANumericalFailureIsRecordedAndTheBatchGoesOn) {
  // A speed bound no falling sand respects: every simulation fails, each is recorded with
  // its reason, and the run still goes through every stage; with no training trajectory
  // left there is no usable dataset, which the exit code says.
  const std::string out = Path("out");
  const testing::Outcome outcome =
      Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set simulator.max_speed=0.001");
  EXPECT_EQ(outcome.exit_code, 1) << outcome.err;
  EXPECT_FALSE(fs::exists(fs::path(out) / "studies/smoke/dataset"));
  EXPECT_NE(outcome.err.find("simulate: 9 jobs, 0 already in the store, 0 ok, 9 failed"), std::string::npos)
      << outcome.err;
  EXPECT_NE(outcome.err.find("above max_speed"), std::string::npos) << outcome.err;
  int failed = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store/simulate")) {
    std::ifstream in(entry.path() / "summary.json");
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    failed += text.find("\"status\": \"failed\"") != std::string::npos;
  }
  EXPECT_EQ(failed, 9);
  EXPECT_NE(outcome.err.find("dataset: 1 jobs, 0 already in the store, 0 ok, 1 failed"), std::string::npos)
      << outcome.err;
  // The failed jobs' summaries (the dataset's lists the 9 it dropped) go through their types too.
  std::optional<DatasetSummary> dataset;
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store/dataset")) {
    if (!dataset) dataset = ReadDatasetSummary(entry.path().string());  // the store's hidden folders hold none
  }
  ASSERT_TRUE(dataset.has_value());
  EXPECT_EQ(dataset->dropped.size(), 9u);
  EXPECT_EQ(ExpectEverySummaryReadsBackToItsBytes(fs::path(out) / "store"),
            (std::set<std::string>{"simulate", "dataset"}));
}

TEST_F(RunTest, ASweepTrainsAndEvaluatesEachPointAndAChangedAxisRetrainsOnlyItsModels) {
  const std::string out = Path("out");
  const testing::Outcome first = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("train: 3 jobs, 0 already in the store, 3 ok"), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("evaluate: 3 jobs, 0 already in the store, 3 ok"), std::string::npos) << first.err;
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  ASSERT_EQ(run.models.size(), 3u);
  EXPECT_EQ(run.models[2].name, "K=1");
  const fs::path evaluate = run.models[2].evaluate;
  const nlohmann::json summary = testing::ReadJson((evaluate / "summary.json").string());
  EXPECT_EQ(summary["status"], "ok");
  EXPECT_EQ(summary["name"], "K=1");
  EXPECT_GT(summary["splits"]["test"]["mean_sinkhorn"].get<double>(), 0);
  EXPECT_TRUE(fs::exists(fs::path(run.models[2].train) / "model.safetensors"));
  // Planning through the base model, then the plan executed in the MPM: Table I's columns.
  EXPECT_NE(first.err.find("plan: 1 jobs, 0 already in the store, 1 ok"), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("execute: 1 jobs, 0 already in the store, 1 ok"), std::string::npos) << first.err;
  const nlohmann::json plan = testing::ReadJson((fs::path(run.plans[0].plan) / "summary.json").string());
  for (const char* column : {"sinkhorn_initial_state", "sinkhorn_initial_trajectory", "sinkhorn_optimal"}) {
    EXPECT_TRUE(plan[column].is_number()) << column;
  }
  EXPECT_LE(plan["J_optimal"].get<double>(), plan["J_initial"].get<double>());  // never worse than the start
  EXPECT_EQ(plan["dense"].size(), 7u);                                          // frames 0..6 of the tiny horizon
  const nlohmann::json executed = testing::ReadJson((fs::path(run.plans[0].execute) / "summary.json").string());
  EXPECT_TRUE(executed["sinkhorn_executed_optimal"].is_number());
  // One more K value: only that model is trained and evaluated.
  const testing::Outcome second =
      Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set sweep.axes.model.K=[1,2,3]");
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.err.find("train: 4 jobs, 3 already in the store, 1 ok"), std::string::npos) << second.err;
  EXPECT_NE(second.err.find("evaluate: 4 jobs, 3 already in the store, 1 ok"), std::string::npos) << second.err;
}

TEST_F(RunTest, TheBaselinesAreScoredOncePerDatasetAsTheirDefinitionsSay) {
  const std::string out = Path("out");
  const testing::Outcome first = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("baseline: 1 jobs, 0 already in the store, 1 ok"), std::string::npos) << first.err;
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  const nlohmann::json summary = testing::ReadJson((fs::path(run.baseline) / "summary.json").string());
  ASSERT_EQ(summary["status"], "ok");
  const int C = summary["start_frame"].get<int>();
  EXPECT_EQ(C, 2);  // the smoke base's C
  // at_rest, against the Sinkhorn divergence computed here from the dataset's frames.
  const std::vector<Trajectory> test = ReadSplit((fs::path(out) / "studies/smoke/dataset/test.h5").string());
  ASSERT_EQ(test.size(), 1u);
  const auto sand = [&](int t) { return SandOf(test[0].position[t], test[0].particle_type); };
  const nlohmann::json at_rest = summary["baselines"]["at_rest"]["splits"]["test"]["per_trajectory"][0];
  ASSERT_EQ(at_rest["sinkhorn"].size(), test[0].position.size() - C - 1);
  for (size_t k = 0; k < at_rest["sinkhorn"].size(); ++k) {
    EXPECT_NEAR(at_rest["sinkhorn"][k].get<double>(), SinkhornDivergence(sand(C + 1 + k), sand(C), {}).value, 1e-12)
        << k;
  }
  EXPECT_TRUE(at_rest["mse_at"].contains("1"));
  // mpm_coarse: its own, coarser sampling (an eighth of the particles at twice the grid
  // spacing), so no MSE.
  const nlohmann::json coarse = summary["baselines"]["mpm_coarse"];
  const double fine = static_cast<double>(sand(0).rows()), coarse_sand = coarse["sand_particles"].get<double>();
  EXPECT_GT(coarse_sand, fine / 16);
  EXPECT_LT(coarse_sand, fine / 4);
  const nlohmann::json coarse_test = coarse["splits"]["test"]["per_trajectory"][0];
  EXPECT_EQ(coarse_test["status"], "ok") << coarse_test["reason"];
  EXPECT_FALSE(coarse_test.contains("mse_at"));
  EXPECT_TRUE(coarse_test["mse"].empty());
  EXPECT_GT(coarse_test["final_w2"].get<double>(), 0);
  // A sweep axis changes no baseline: the stored one is reused.
  const testing::Outcome second =
      Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set sweep.axes.model.K=[1,2,3]");
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.err.find("baseline: 1 jobs, 1 already in the store, 0 ok"), std::string::npos) << second.err;
}

TEST_F(RunTest, ATrainJobKilledBetweenSavedStatesResumesFromTheLastAndEndsBitIdentical) {
  // Models of 200 steps, trained one at a time, their state saved every 30; killed once
  // the first saved step 60.
  const std::string study = std::string(kTiny) + " --set sweep.base.train.steps=200";
  const std::string out = Path("killed"), whole = Path("whole");
  const pid_t child = Spawn(std::string(GRAIN_EXECUTABLE) + " --threads 1 run " + Study() + " --out " + out +
                            " --jobs 1" + study + " --set sweep.base.train.checkpoint_every=30 >/dev/null 2>&1");
  ASSERT_FALSE(testing::WaitForRunningLog(out, "train", "saved the training state at step 60").empty());
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  ASSERT_EQ(CompleteJobs(out, "train"), 0) << "the job finished before the kill";
  const testing::Outcome resumed = Run("--threads 1 run " + Study() + " --out " + out + " --jobs 1" + study +
                                       " --set sweep.base.train.checkpoint_every=30");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  std::string text;
  for (const auto& model : run.models) {
    std::ifstream log(fs::path(model.train) / "job.log");
    const std::string one((std::istreambuf_iterator<char>(log)), {});
    if (one.find("resumed") != std::string::npos) text += one;
    EXPECT_FALSE(fs::exists(fs::path(model.train) / "resume")) << "the state stays behind in the store";
  }
  // One job resumed, at the last state saved before the kill: at most checkpoint_every
  // steps lost.
  std::smatch match;
  ASSERT_TRUE(std::regex_search(text, match, std::regex(R"(resumed from the training state at step (\d+))"))) << text;
  EXPECT_GE(std::stoi(match[1]), 60) << text;
  // The same models trained without interruption (and without saved states: the same jobs).
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + whole + " --jobs 1" + study +
                " --set sweep.base.train.checkpoint_every=0")
                .exit_code,
            0);
  const StudyRecord reference = ReadStudyRecord((fs::path(whole) / "studies/smoke").string());
  ASSERT_EQ(reference.models.size(), run.models.size());
  for (size_t m = 0; m < run.models.size(); ++m) {
    EXPECT_EQ(fs::path(reference.models[m].train).filename(), fs::path(run.models[m].train).filename());
    std::string why;
    EXPECT_TRUE(testing::SameModel(run.models[m].train, reference.models[m].train, &why))
        << run.models[m].name << ": " << why;
  }
  // And so do every metric of the two studies.
  const testing::Outcome compared = Run("compare " + (fs::path(whole) / "studies/smoke").string() + " " +
                                        (fs::path(out) / "studies/smoke").string() + " --out " + Path("compare"));
  EXPECT_NE(compared.out.find(" 0 changed"), std::string::npos) << compared.out;
}

TEST_F(RunTest, ATrainJobLogsStepLossRateSpeedAndEta) {
  const std::string out = Path("out");
  const testing::Outcome outcome = Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --log-every 5");
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  std::ifstream log(fs::path(run.models[0].train) / "job.log");
  const std::string text((std::istreambuf_iterator<char>(log)), {});
  const std::regex line(R"(step (\d+)/20 loss [0-9.e+-]+ lr [0-9.e+-]+ \|grad\| [0-9.e+-]+ [0-9.]+ steps/s ETA \d+ s)");
  std::vector<int> steps;
  for (std::sregex_iterator it(text.begin(), text.end(), line), end; it != end; ++it)
    steps.push_back(std::stoi((*it)[1]));
  EXPECT_EQ(steps, (std::vector<int>{5, 10, 15, 20})) << text;
  EXPECT_LT(text.find("start train"), text.find("step 5/20"));
  EXPECT_LT(text.find("step 20/20"), text.find("end status ok"));
}

TEST_F(RunTest, AModelWhoseTrainingDivergesIsRecordedFailedAndTheSweepGoesOn) {
  const std::string out = Path("out");
  // Adam's steps are about the learning rate in size: 1e30 overflows the weights at once.
  const testing::Outcome outcome =
      Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set sweep.axes.train.learning_rate=[1e30]");
  EXPECT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_NE(outcome.err.find("train: 4 jobs, 0 already in the store, 3 ok, 1 failed"), std::string::npos)
      << outcome.err;
  EXPECT_NE(outcome.err.find("evaluate: 4 jobs, 0 already in the store, 3 ok, 1 failed"), std::string::npos)
      << outcome.err;
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  const nlohmann::json summary = testing::ReadJson((fs::path(run.models[3].evaluate) / "summary.json").string());
  EXPECT_EQ(summary["status"], "failed");
  EXPECT_NE(summary["reason"].get<std::string>().find("training failed: the training loss became"), std::string::npos)
      << summary["reason"];
}

// model.precision bf16 trains another model than fp32 (the products are rounded), and the
// same bits run again; model.rollout_precision bf16 rolls the fp32 model out in bf16; where
// bf16 cannot run (GRAIN_DISABLE_BF16 stands in for a CPU without AMX) it trains the fp32
// model exactly, after one line saying so.
TEST_F(RunTest, ABf16ModelDiffersFromFp32AndWithoutBf16ItIsTheFp32ModelAfterOneNotice) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const std::string dataset = (fs::path(out) / "studies/smoke/dataset").string();
  const std::string model = "model: {K: 2, C: 2, latent: 32, hidden: 32";
  std::ofstream(Path("fp32.yaml")) << model << "}\ntrain: {steps: 30}\n";
  std::ofstream(Path("bf16.yaml")) << model << ", precision: bf16}\ntrain: {steps: 30}\n";
  const auto train = [&](const std::string& config, const std::string& to) {
    return Run("--threads 1 train " + dataset + " --config " + Path(config) + " --out " + Path(to));
  };
  // The bf16 parts run wherever the CPU has the units, and there the kernel must be usable.
  if (bf16::CpuHasBf16Units()) ASSERT_TRUE(bf16::Available()) << bf16::Unavailable();
  ASSERT_EQ(train("fp32.yaml", "m32").exit_code, 0);
  std::string why;
  // The fp32 model evaluated with model.rollout_precision bf16 (the same model config
  // otherwise): its rollouts run in bf16, and its summary says so.
  std::ofstream(Path("rollouts.yaml")) << model << ", rollout_precision: bf16}\ntrain: {steps: 30}\n";
  const std::string checkpoint = Path("m32") + "/model.safetensors";
  for (const auto& [config, to] : {std::pair<std::string, std::string>{"fp32.yaml", "e32"}, {"rollouts.yaml", "e16"}}) {
    const testing::Outcome evaluated =
        Run("evaluate " + checkpoint + " " + dataset + " --config " + Path(config) + " --out " + Path(to));
    ASSERT_EQ(evaluated.exit_code, 0) << evaluated.err;
  }
  const auto e32 = nlohmann::json::parse(testing::ReadText(Path("e32") + "/summary.json"));
  const auto e16 = nlohmann::json::parse(testing::ReadText(Path("e16") + "/summary.json"));
  EXPECT_EQ(e32["precision"], "fp32");
  EXPECT_EQ(e16["precision"], bf16::Available() ? "bf16" : "fp32");
  if (bf16::Available()) {
    EXPECT_NE(e16["splits"]["test"]["mean_sinkhorn"], e32["splits"]["test"]["mean_sinkhorn"]);
  }
  if (bf16::Available()) {
    const testing::Outcome bf16 = train("bf16.yaml", "m16");
    ASSERT_EQ(bf16.exit_code, 0) << bf16.err;
    EXPECT_EQ(bf16.err.find("runs in fp32"), std::string::npos) << bf16.err;
    EXPECT_FALSE(testing::SameModel(Path("m16"), Path("m32"), &why));
    ASSERT_EQ(train("bf16.yaml", "m16_again").exit_code, 0);
    EXPECT_TRUE(testing::SameModel(Path("m16"), Path("m16_again"), &why)) << why;
  }
  setenv("GRAIN_DISABLE_BF16", "1", 1);
  const testing::Outcome fallback = train("bf16.yaml", "m16_off");
  unsetenv("GRAIN_DISABLE_BF16");
  ASSERT_EQ(fallback.exit_code, 0) << fallback.err;
  const std::string notice = "grain: bf16 products run in fp32 here: GRAIN_DISABLE_BF16 is set\n";
  const size_t at = fallback.err.find(notice);
  ASSERT_NE(at, std::string::npos) << fallback.err;
  EXPECT_EQ(fallback.err.find(notice, at + 1), std::string::npos) << "more than one notice: " << fallback.err;
  EXPECT_TRUE(testing::SameModel(Path("m16_off"), Path("m32"), &why)) << why;
}

// The "N in the store" of a stage's line in a dry run; -1 when the stage has none.
int StoredInDryRun(const std::string& out, const std::string& stage) {
  const std::string prefix = "  " + stage + " ";
  for (size_t at = out.find(prefix); at != std::string::npos; at = out.find(prefix, at + 1)) {
    const size_t comma = out.find(',', at), stored = out.find(" in the store", at);
    if (comma == std::string::npos || stored == std::string::npos) break;
    return std::stoi(out.substr(comma + 1, stored - comma - 1));
  }
  return -1;
}

// A job's address follows from its config alone: a bf16 study run here is entirely in the
// store whether or not the host asking can run bf16 (GRAIN_DISABLE_BF16 stands in for one
// that cannot), and its train, evaluate and plan jobs are not the fp32 study's, on a CPU
// with bf16 units or without.
TEST_F(RunTest, ABf16StudysJobAddressesFollowFromItsConfigAloneNotFromTheHost) {
  const std::string out = Path("out");
  const std::string run = "--threads 1 run " + Study() + " --out " + out + kTiny;
  const std::string bf16 = " --set sweep.base.model.precision=bf16";
  const testing::Outcome first = Run(run + bf16);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const auto dry = [&](const std::string& sets) {
    const testing::Outcome outcome = Run(run + sets + " --dry-run");
    EXPECT_EQ(outcome.exit_code, 0) << outcome.err;
    return outcome.out + outcome.err;
  };
  const std::string here = dry(bf16);
  setenv("GRAIN_DISABLE_BF16", "1", 1);
  const std::string without = dry(bf16);
  unsetenv("GRAIN_DISABLE_BF16");
  const std::string fp32 = dry("");
  for (const char* stage : {"simulate", "dataset", "train", "evaluate", "plan"}) {
    EXPECT_EQ(StoredInDryRun(without, stage), StoredInDryRun(here, stage)) << stage << "\n" << without;
    EXPECT_GT(StoredInDryRun(here, stage), 0) << stage << "\n" << here;
  }
  EXPECT_GT(StoredInDryRun(fp32, "dataset"), 0) << fp32;
  for (const char* stage : {"train", "evaluate", "plan"})
    EXPECT_EQ(StoredInDryRun(fp32, stage), 0) << stage << "\n" << fp32;
}

TEST_F(RunTest, GrainTrainKilledResumesByHandFromTheFolderItLeftAndEndsBitIdentical) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const std::string dataset = (fs::path(out) / "studies/smoke/dataset").string();
  std::ofstream(Path("point.yaml")) << "model: {K: 1, C: 2, latent: 16, hidden: 16}\n"
                                    << "train: {steps: 3000, checkpoint_every: 50}\n";
  const std::string train = "--threads 1 train " + dataset + " --config " + Path("point.yaml");
  const pid_t child = Spawn(std::string(GRAIN_EXECUTABLE) + " " + train + " --out " + Path("killed") +
                            " >/dev/null 2>" + Path("killed.err"));
  // Killed once a state is saved in the folder it writes (--out's temporary: OUT.tmp.<pid>).
  const fs::path left = Path("killed.tmp." + std::to_string(child));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!fs::exists(left / "resume" / "state.safetensors") && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  ASSERT_TRUE(fs::exists(left / "resume" / "state.safetensors")) << testing::ReadText(Path("killed.err"));
  ASSERT_FALSE(fs::exists(Path("killed"))) << "it finished before the kill";
  const testing::Outcome resumed = Run(train + " --out " + Path("resumed") + " --resume " + left.string());
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("train: resumed from the training state at step "), std::string::npos) << resumed.err;
  EXPECT_FALSE(fs::exists(Path("resumed/resume")));
  ASSERT_EQ(Run(train + " --out " + Path("whole")).exit_code, 0);
  std::string why;
  EXPECT_TRUE(testing::SameModel(Path("resumed"), Path("whole"), &why)) << why;
  // A state trained at another thread count would not end bit-identical: refused, as is
  // one from another model, and a folder without one.
  const testing::Outcome threads = Run("--threads 2 train " + dataset + " --config " + Path("point.yaml") + " --out " +
                                       Path("threads") + " --resume " + left.string());
  EXPECT_EQ(threads.exit_code, 2);
  EXPECT_NE(threads.err.find("thread count"), std::string::npos) << threads.err;
  std::ofstream(Path("other.yaml")) << "model: {K: 2, C: 2, latent: 16, hidden: 16}\ntrain: {steps: 3000}\n";
  const testing::Outcome other = Run("--threads 1 train " + dataset + " --config " + Path("other.yaml") + " --out " +
                                     Path("other") + " --resume " + left.string());
  EXPECT_EQ(other.exit_code, 2);
  EXPECT_NE(other.err.find("a training state of another job"), std::string::npos) << other.err;
  const testing::Outcome none = Run(train + " --out " + Path("none") + " --resume " + Path("whole"));
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("holds no training state"), std::string::npos) << none.err;
}

TEST_F(RunTest, TrainRolloutAndEvaluateRunByHandAndRejectBadInputs) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const std::string dataset = (fs::path(out) / "studies/smoke/dataset").string();
  const std::string model = Path("model");
  std::ofstream(Path("point.yaml")) << "model: {K: 1, C: 2, latent: 8, hidden: 8}\ntrain: {steps: 10}\n";
  const testing::Outcome train =
      Run("--threads 1 train " + dataset + " --config " + Path("point.yaml") + " --out " + model);
  ASSERT_EQ(train.exit_code, 0) << train.err;
  const std::string checkpoint = model + "/model.safetensors";
  EXPECT_TRUE(fs::exists(checkpoint));
  const testing::Outcome rollout =
      Run("rollout " + checkpoint + " " + dataset + " --split valid --out " + Path("r.h5"));
  ASSERT_EQ(rollout.exit_code, 0) << rollout.err;
  const std::vector<Trajectory> rolled = ReadSplit(Path("r.h5"));
  ASSERT_EQ(rolled.size(), 1u);
  EXPECT_EQ(rolled[0].position.size(), 10u);
  const testing::Outcome evaluate =
      Run("evaluate " + checkpoint + " " + dataset + " --config " + Path("point.yaml") + " --out " + Path("eval"));
  ASSERT_EQ(evaluate.exit_code, 0) << evaluate.err;
  EXPECT_EQ(testing::ReadJson(Path("eval/summary.json"))["splits"]["test"]["trajectories"], 1);

  // A dataset folder without its metadata.
  fs::create_directories(Path("bare"));
  fs::copy_file(fs::path(dataset) / "train.h5", Path("bare/train.h5"));
  const testing::Outcome bare =
      Run("train " + Path("bare") + " --config " + Path("point.yaml") + " --out " + Path("m2"));
  EXPECT_EQ(bare.exit_code, 2);
  EXPECT_NE(bare.err.find("it has no metadata.json"), std::string::npos) << bare.err;
  // A checkpoint of another model config.
  std::ofstream(Path("other.yaml")) << "model: {K: 4, C: 2, latent: 8, hidden: 8}\n";
  const testing::Outcome other =
      Run("evaluate " + checkpoint + " " + dataset + " --config " + Path("other.yaml") + " --out " + Path("eval2"));
  EXPECT_EQ(other.exit_code, 2);
  EXPECT_NE(other.err.find("model.K is 1 in the checkpoint but 4 in the config"), std::string::npos) << other.err;
  EXPECT_FALSE(fs::exists(Path("eval2")));
  // A sweep point the study does not have, and a trajectory index out of range.
  const testing::Outcome point = Run("train " + dataset + " --study " + Study() + " --point K=7 --out " + Path("m3"));
  EXPECT_EQ(point.exit_code, 2);
  EXPECT_NE(point.err.find("its points: base, loss=granular_rigid, K=1"), std::string::npos) << point.err;
  const testing::Outcome index = Run("rollout " + checkpoint + " " + dataset + " --index 5 --out " + Path("r2.h5"));
  EXPECT_EQ(index.exit_code, 2);
  EXPECT_NE(index.err.find("valid: 0..0"), std::string::npos) << index.err;
  // A dataset whose evaluated splits are empty is nothing to evaluate (it reported ok), and
  // a study that would make one is refused before any work.
  fs::create_directories(Path("hollow"));
  // Its metadata without the counts of the splits it had (which would contradict these).
  nlohmann::json hollow_metadata = testing::ReadJson((fs::path(dataset) / "metadata.json").string());
  hollow_metadata.erase("trajectories");
  std::ofstream(Path("hollow/metadata.json")) << hollow_metadata.dump();
  for (const char* split : {"train", "valid", "test"}) WriteSplit(Path(std::string("hollow/") + split + ".h5"), {});
  const testing::Outcome hollow =
      Run("evaluate " + checkpoint + " " + Path("hollow") + " --config " + Path("point.yaml") + " --out " + Path("e3"));
  EXPECT_EQ(hollow.exit_code, 2);
  EXPECT_NE(hollow.err.find("valid and test splits hold no trajectories"), std::string::npos) << hollow.err;
  EXPECT_FALSE(fs::exists(Path("e3")));
  const testing::Outcome none =
      Run("run " + Study() + " --out " + out + " --dry-run --set dataset.valid=0" + " --set dataset.test=0");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("dataset.valid and dataset.test are both 0"), std::string::npos) << none.err;
}

TEST_F(RunTest, PlanByHandRejectsABadTargetPlannerOrBudgetWithExit2) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const std::string dataset = (fs::path(out) / "studies/smoke/dataset").string();
  const std::string base = "plan " + dataset + " --study " + Study() + " --dynamics mpm" + kTiny;
  // A target of 5 particles: the scene has hundreds.
  Positionsd five(5, 3);
  five.setZero();
  WritePositions(Path("five.npy"), five);
  const testing::Outcome target = Run(base + " --target " + Path("five.npy") + " --out " + Path("p1"));
  EXPECT_EQ(target.exit_code, 2);
  EXPECT_NE(target.err.find("has 5 sand particles; the scene has"), std::string::npos) << target.err;
  const testing::Outcome planner = Run(base + " --planner nlopt:LN_NOPE --out " + Path("p2"));
  EXPECT_EQ(planner.exit_code, 2);
  EXPECT_NE(planner.err.find("valid: GN_DIRECT"), std::string::npos) << planner.err;
  const testing::Outcome budget = Run(base + " --set planning.planner.budget=0 --out " + Path("p3"));
  EXPECT_EQ(budget.exit_code, 2);
  EXPECT_NE(budget.err.find("planning.planner.budget' must be >= 1"), std::string::npos) << budget.err;
  // A seed that would wrap to 2^64 - 1, and a via-point that is not a number.
  const testing::Outcome seed = Run(base + " --seed -1 --out " + Path("p5"));
  EXPECT_EQ(seed.exit_code, 2);
  EXPECT_NE(seed.err.find("--seed -1: give a seed >= 0"), std::string::npos) << seed.err;
  const testing::Outcome start = Run(base + " --start nan,0,0,0,0,0,0,0,0,0,0,0 --out " + Path("p6"));
  EXPECT_EQ(start.exit_code, 2);
  EXPECT_NE(start.err.find("--start: every via-point must be a finite number"), std::string::npos) << start.err;
  // A frame before the first is not the last one.
  const testing::Outcome frame = Run("render " + dataset + " --frame -5 --out " + Path("f.png"));
  EXPECT_EQ(frame.exit_code, 2);
  EXPECT_NE(frame.err.find("--frame -5"), std::string::npos) << frame.err;
  // And a good one: the oracle planner through the MPM on the tiny horizon.
  const testing::Outcome good = Run(base + " --out " + Path("p4"));
  EXPECT_EQ(good.exit_code, 0) << good.err;
  EXPECT_TRUE(testing::ReadJson(Path("p4/summary.json"))["sinkhorn_optimal"].is_number());
}

// The report in headless Chromium: the DOM after its scripts ran.
std::string ReportDom(const std::string& report, const std::string& profile) {
  const std::string command =
      "chromium --headless --no-sandbox --disable-gpu --no-first-run "
      "--disable-background-networking --disable-component-update --disable-sync "
      "--user-data-dir=" +
      profile + " --virtual-time-budget=15000 --dump-dom file://" + report + " 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return "";
  std::string dom;
  char buffer[65536];
  for (size_t n; (n = fread(buffer, 1, sizeof(buffer), pipe)) > 0;) dom.append(buffer, n);
  pclose(pipe);
  return dom;
}

size_t Count(const std::string& text, const std::string& what) {
  size_t count = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++count;
  return count;
}

TEST_F(RunTest, TheReportRendersEveryChartAndImageInHeadlessChromiumWithoutErrors) {
  const std::string out = Path("out");
  const testing::Outcome run = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string report = fs::absolute(fs::path(out) / "studies/smoke/report.html").string();
  ASSERT_TRUE(fs::exists(report));
  const std::string dom = ReportDom(report, Path("chromium"));
  ASSERT_FALSE(dom.empty()) << "chromium did not run";
  const size_t charts = Count(dom, "class=\"chart");
  EXPECT_GE(charts, 5u);
  // vega-embed puts an <svg> in each chart's container.
  size_t drawn = 0;
  for (size_t at = dom.find("class=\"chart"); at != std::string::npos; at = dom.find("class=\"chart", at + 1)) {
    const size_t next = dom.find("class=\"chart", at + 1);
    drawn += dom.substr(at, (next == std::string::npos ? dom.size() : next) - at).find("<svg") != std::string::npos;
  }
  EXPECT_EQ(drawn, charts);
  // The page's own count, once every chart was embedded: images that loaded of all, and
  // the errors its window.onerror and vega-embed collected (the console has no errors).
  const std::smatch status = [&] {
    std::smatch m;
    static const std::regex pattern("charts (\\d+) images (\\d+)/(\\d+) videos (\\d+)/(\\d+) errors (\\d+)");
    std::regex_search(dom, m, pattern);
    return m;
  }();
  ASSERT_EQ(status.size(), 7u) << "the report's scripts did not finish";
  EXPECT_EQ(std::stoul(status[1]), charts);
  EXPECT_GE(std::stoul(status[3]), 6u);
  EXPECT_EQ(status[2], status[3]) << "images that did not load";
  EXPECT_GE(std::stoul(status[5]), 1u);
  EXPECT_EQ(status[4], status[5]) << "videos the browser could not open";
  EXPECT_EQ(status[6], "0") << dom.substr(dom.find("id=\"status\""), 400);
  EXPECT_NE(dom.find("No job failed."), std::string::npos);
}

TEST_F(RunTest, AStudyWithAFailedJobStillGetsAReportThatListsTheFailure) {
  const std::string out = Path("out");
  const testing::Outcome run =
      Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --set sweep.axes.train.learning_rate=[1e30]");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::ifstream in(fs::path(out) / "studies/smoke/report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(html.find("class=\"failures\""), std::string::npos);
  EXPECT_NE(html.find("the training loss became"), std::string::npos);
}

TEST_F(RunTest, CompareFindsNoChangeBetweenIdenticalStudiesAndNamesAMetricThatGotWorse) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const fs::path study = fs::path(out) / "studies/smoke";
  const testing::Outcome same = Run("compare " + study.string() + " " + study.string() + " --out " + Path("c1"));
  EXPECT_EQ(same.exit_code, 0) << same.out << same.err;
  EXPECT_NE(same.out.find(" 0 changed, 0 worse"), std::string::npos) << same.out;
  EXPECT_TRUE(fs::exists(Path("c1/compare.html")));

  // A copy of the study whose base model's test rollouts are 50 % worse.
  const fs::path worse = fs::path(out) / "studies/worse";
  fs::copy(study, worse, fs::copy_options::recursive | fs::copy_options::copy_symlinks);
  nlohmann::json run = testing::ReadJson((worse / "run.json").string());
  const fs::path evaluated = ReadStudyRecord(worse.string()).models[0].evaluate;
  const fs::path copy = fs::path(out) / "store/evaluate/worse";  // a job folder of the store, as records name
  fs::copy(evaluated, copy, fs::copy_options::recursive);
  nlohmann::json summary = testing::ReadJson((copy / "summary.json").string());
  summary["splits"]["test"]["mean_sinkhorn"] = 1.5 * summary["splits"]["test"]["mean_sinkhorn"].get<double>();
  std::ofstream(copy / "summary.json") << summary.dump(1);
  WriteManifest(copy.string(), ManifestOf(copy.string()));  // as the job would have written it
  run["sweep"]["models"][0]["evaluate"] = copy.string();
  std::ofstream(worse / "run.json") << run.dump(1);
  const testing::Outcome regressed = Run("compare " + study.string() + " " + worse.string() + " --out " + Path("c2"));
  EXPECT_EQ(regressed.exit_code, 1) << regressed.out << regressed.err;
  EXPECT_NE(regressed.out.find("regression: evaluate/base/test/mean_sinkhorn"), std::string::npos) << regressed.out;
  // A tolerance of 60 % for that metric lets it pass.
  std::ofstream(Path("tolerance.yaml")) << "evaluate/base/test/mean_sinkhorn: 0.6\n";
  const testing::Outcome tolerated = Run("compare " + study.string() + " " + worse.string() + " --tolerance " +
                                         Path("tolerance.yaml") + " --out " + Path("c3"));
  EXPECT_EQ(tolerated.exit_code, 0) << tolerated.out << tolerated.err;
  // A bad tolerance file is an input error.
  std::ofstream(Path("bad.yaml")) << "default: lots\n";
  EXPECT_EQ(Run("compare " + study.string() + " " + worse.string() + " --tolerance " + Path("bad.yaml") + " --out " +
                Path("c4"))
                .exit_code,
            2);
}

TEST_F(RunTest, AStudyMovedWholeIsReportedAndComparedFromItsRecordsRelativePaths) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const std::string text = testing::ReadText((fs::path(out) / "studies/smoke/run.json").string());
  EXPECT_EQ(text.find(out), std::string::npos) << "run.json names the out folder: " << text.substr(0, 400);
  EXPECT_NE(text.find("\"schema\": 2"), std::string::npos);
  const std::string report = testing::ReadText((fs::path(out) / "studies/smoke/report.html").string());
  // Moved whole: the record's paths, the dataset link and the report still hold.
  const std::string moved = Path("moved");
  fs::rename(out, moved);
  const fs::path study = fs::path(moved) / "studies/smoke";
  EXPECT_TRUE(fs::exists(study / "dataset/metadata.json"));
  const StudyRecord record = ReadStudyRecord(study.string());
  ASSERT_FALSE(record.models.empty());
  EXPECT_TRUE(fs::exists(fs::path(record.models[0].evaluate) / "summary.json")) << record.models[0].evaluate;
  fs::remove(study / "report.html");
  const testing::Outcome reported = Run("report " + study.string());
  ASSERT_EQ(reported.exit_code, 0) << reported.err;
  EXPECT_TRUE(testing::ReadText((study / "report.html").string()) == report) << "the moved study's report differs";
  const testing::Outcome compared = Run("compare " + study.string() + " " + study.string() + " --out " + Path("c"));
  EXPECT_EQ(compared.exit_code, 0) << compared.out << compared.err;
  EXPECT_NE(compared.out.find(" 0 changed, 0 worse"), std::string::npos) << compared.out;
}

TEST_F(RunTest, ForcingAStageRedoesItAndTheStagesAfterIt) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const testing::Outcome forced = Run("--threads 1 run " + Study() + " --out " + out + kTiny + " --force simulate");
  ASSERT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_NE(forced.err.find("simulate: 9 jobs, 0 already in the store, 9 ok"), std::string::npos) << forced.err;
  EXPECT_NE(forced.err.find("dataset: 1 jobs, 0 already in the store, 1 ok"), std::string::npos) << forced.err;
  EXPECT_EQ(ReadSplit((fs::path(out) / "studies/smoke/dataset/train.h5").string()).size(), 6u);
}

// Issue 37: a stored job whose model had one byte changed is never served. The next run
// names it and the file, sets the folder aside (kept), trains it again to the same bytes
// (one thread, one machine) and reuses the rest.
TEST_F(RunTest, AStoredJobDamagedInItsOutputsIsNamedSetAsideAndRedoneToTheSameBytes) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  const fs::path model = fs::path(out) / run.models[0].train / "model.safetensors";
  const std::string before = FileSha256(model.string());
  {
    std::fstream io(model, std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(static_cast<std::streamoff>(fs::file_size(model) / 2));
    const char byte = static_cast<char>(io.get());
    io.seekp(static_cast<std::streamoff>(fs::file_size(model) / 2));
    io.put(static_cast<char>(byte ^ 0x10));
  }
  const testing::Outcome again = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("train: 3 jobs, 2 already in the store, 1 ok"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("damaged in the store (model.safetensors: its content differs from the manifest's digest)"),
            std::string::npos)
      << again.err;
  EXPECT_NE(again.err.find("evaluate: 3 jobs, 3 already in the store"), std::string::npos) << again.err;
  EXPECT_EQ(FileSha256(model.string()), before);
  int aside = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(out) / "store/train")) {
    aside += entry.path().filename().string().rfind(".damaged-", 0) == 0;
  }
  EXPECT_EQ(aside, 1);
  const testing::Outcome third = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  EXPECT_NE(third.err.find("train: 3 jobs, 3 already in the store, 0 ok"), std::string::npos) << third.err;
}

// Issue 37: a summary stripped of a metric is not a result that lacks it. Its job's
// manifest says what it was: compare names the file (exit 2, an input error), never a
// regression (exit 1, which CI reads as a slower or worse build).
TEST_F(RunTest, CompareNamesASummaryDamagedSinceItsJobWroteItInsteadOfReportingARegression) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  const fs::path summary = fs::path(out) / run.models[0].evaluate / "summary.json";
  nlohmann::json json = nlohmann::json::parse(testing::ReadText(summary.string()));
  ASSERT_TRUE(json["splits"]["test"].contains("mean_sinkhorn"));
  json["splits"]["test"].erase("mean_sinkhorn");
  std::ofstream(summary) << json.dump(1) << "\n";
  const testing::Outcome compared =
      Run("compare " + out + "/studies/smoke " + out + "/studies/smoke --out " + Path("compare"));
  EXPECT_EQ(compared.exit_code, 2) << compared.out << compared.err;
  EXPECT_NE(compared.err.find(summary.filename().string()), std::string::npos) << compared.err;
  EXPECT_NE(compared.err.find("damaged"), std::string::npos) << compared.err;
  EXPECT_EQ(compared.out.find("regression"), std::string::npos) << compared.out;
}

// A store pruned to its records (what results/ holds) still serves a dry run and the
// report; a run redoes a pruned job only when a job that runs reads its outputs, and the
// job redone gives the file its manifest said was left out.
TEST_F(RunTest, APrunedStoreServesItsRecordsAndRedoesAJobOnlyForAJobThatReadsItsOutputs) {
  const std::string out = Path("out");
  ASSERT_EQ(Run("--threads 1 run " + Study() + " --out " + out + kTiny).exit_code, 0);
  const testing::Outcome pruned = Run("prune " + out);
  ASSERT_EQ(pruned.exit_code, 0) << pruned.err;
  EXPECT_NE(pruned.out.find("jobs pruned to their records"), std::string::npos) << pruned.out;
  for (const auto& entry : fs::recursive_directory_iterator(fs::path(out) / "store")) {
    const std::string name = entry.path().filename().string();
    EXPECT_TRUE(!entry.is_regular_file() || name == "summary.json" || name == kManifestFile || name == "job.log" ||
                name.rfind(".lock-", 0) == 0)
        << entry.path();
  }
  const testing::Outcome dry = Run("run " + Study() + " --out " + out + " --dry-run" + kTiny);
  ASSERT_EQ(dry.exit_code, 0) << dry.err;
  EXPECT_NE(dry.out.find("simulate    9 jobs,   9 in the store"), std::string::npos) << dry.out;
  EXPECT_NE(dry.out.find("render      4 jobs,   4 in the store"), std::string::npos) << dry.out;
  EXPECT_EQ(Run("report " + out + "/studies/smoke").exit_code, 0);
  // One evaluation gone: it reads its model and the dataset, which read the simulations.
  const StudyRecord run = ReadStudyRecord((fs::path(out) / "studies/smoke").string());
  Manifest left;
  ASSERT_TRUE(ReadManifest((fs::path(out) / run.models[0].train).string(), &left));
  fs::remove_all(fs::path(out) / run.models[0].evaluate);
  const testing::Outcome dry_again = Run("run " + Study() + " --out " + out + " --dry-run" + kTiny);
  EXPECT_NE(dry_again.out.find("the store holds its records only"), std::string::npos) << dry_again.out;
  const testing::Outcome again = Run("--threads 1 run " + Study() + " --out " + out + kTiny);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("simulate: 9 jobs, 0 already in the store, 9 ok"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("train: 3 jobs, 2 already in the store, 1 ok"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("evaluate: 3 jobs, 2 already in the store, 1 ok"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("plan: "), std::string::npos);
  EXPECT_EQ(OkCount(again.err, "plan"), 0) << again.err;
  EXPECT_EQ(OkCount(again.err, "render"), 0) << again.err;
  const auto model = std::find_if(left.left_out.begin(), left.left_out.end(),
                                  [](const ManifestEntry& e) { return e.path == "model.safetensors"; });
  ASSERT_NE(model, left.left_out.end());
  EXPECT_EQ(FileSha256((fs::path(out) / run.models[0].train / "model.safetensors").string()), model->sha256);
}

TEST_F(RunTest, DryRunPrintsTheGraphAndDoesNothing) {
  const testing::Outcome outcome = Run("run " + Study() + " --out " + Path("out") + " --dry-run" + kTiny);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_NE(outcome.out.find("simulate    9 jobs,   0 in the store"), std::string::npos) << outcome.out;
  EXPECT_NE(outcome.out.find("dataset     1 jobs"), std::string::npos) << outcome.out;
  EXPECT_FALSE(fs::exists(Path("out")));
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// Issue 22 end to end: a sweep with replicates 2 of a model told the cup's shape
// (cup_features: distance) and rolled out with the contact constraint trains both seeds,
// evaluates both with the containment records, and plans through the first; the second
// replicate is exactly the model `grain train` makes alone with that seed.
TEST_F(RunTest, AReplicateIsTheModelTrainedAloneWithItsSeedAndCupFeaturesRunThroughEveryStage) {
  const std::string out = Path("out");
  const std::string sets = std::string(kTiny) +
                           " --set sweep.replicates=2 --set sweep.base.model.cup_features=distance"
                           " --set sweep.base.model.cup_contact=project";
  const testing::Outcome run = Run("--threads 1 run " + Study() + " --out " + out + sets);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const StudyRecord record = ReadStudyRecord(out + "/studies/smoke");
  ASSERT_EQ(record.models.size(), 6u);  // the smoke sweep's three points, two seeds each
  EXPECT_EQ(record.models[0].name, "base");
  EXPECT_EQ(record.models[1].name, "base,seed=2");
  EXPECT_EQ(record.models[1].replicate_of, "base");
  EXPECT_EQ(record.models[1].replicate, 1);
  for (const ModelRecord& model : record.models) {
    const auto evaluated = testing::ReadJson(model.evaluate + "/summary.json");
    EXPECT_EQ(evaluated["status"], "ok") << evaluated.dump();
    EXPECT_EQ(evaluated["cup_contact"], "project");
    const auto& test = evaluated["splits"]["test"];
    EXPECT_TRUE(test.contains("mean_cavity_outside")) << test.dump();
    EXPECT_TRUE(test["per_trajectory"][0]["cavity_outside"].is_array());
  }
  ASSERT_FALSE(record.plans.empty());
  EXPECT_EQ(testing::ReadJson(record.plans[0].plan + "/summary.json")["cup_contact"], "project");
  const std::string dataset = (fs::path(out) / "studies/smoke/dataset").string();
  // The replicate's point as a config of its own (the base's with train.seed 2), trained alone.
  std::string config = testing::ReadJson(record.models[0].train + "/summary.json")["config"].get<std::string>();
  const size_t seed = config.find("seed: 1");
  ASSERT_NE(seed, std::string::npos) << config;
  config.replace(seed, 7, "seed: 2");
  std::ofstream(Path("seed2.yaml")) << config;
  const testing::Outcome alone = Run("--threads 1 train " + dataset + " --config " + Path("seed2.yaml") + " --study " +
                                     Study() + " --out " + Path("alone"));
  ASSERT_EQ(alone.exit_code, 0) << alone.err;
  std::string why;
  EXPECT_TRUE(testing::SameModel(record.models[1].train, Path("alone"), &why)) << why;
  EXPECT_FALSE(testing::SameModel(record.models[0].train, Path("alone"), &why));
}

}  // namespace
}  // namespace grain
