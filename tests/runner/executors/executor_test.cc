#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "runner/executors/local.h"
#include "runner/executors/scheduler.h"
#include "tests/test_util.h"

namespace grain {
namespace {

class ExecutorTest : public testing::TempDirTest {};

// A job that appends progress lines to its job.log while it runs, as a train job does.
StageJob SlowJob(const std::string& label, const std::string& hash) {
  StageJob job;
  job.stage = Stage::kSimulate;
  job.hash = hash;
  job.label = label;
  job.run = [label](const std::string& folder) {
    for (int step = 1; step <= 3; ++step) {
      {
        std::ofstream log(std::filesystem::path(folder) / "job.log", std::ios::app);
        log << label << " step " << step << "/3\n";
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(400));
    }
    return StageSummary(SimulateSummary{});
  };
  return job;
}

TEST_F(ExecutorTest, RunningJobsShowTheLastLineOfTheirLogWhileTheyRun) {
  const Store store(Path("store"));
  ExecutorOptions options;
  options.jobs = 2;
  options.threads = 2;
  options.progress_seconds = 0.1;
  ::testing::internal::CaptureStderr();
  const StageRecord report =
      RunStage(Stage::kSimulate, {SlowJob("first", "a1"), SlowJob("second", "b2")}, store, options);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(report.ok, 2);
  for (const char* line :
       {"running first: first step 1/3", "running first: first step 3/3", "running second: second step 2/3"}) {
    EXPECT_NE(err.find(line), std::string::npos) << line << "\n" << err;
  }
  // The executor's own lines and the job's are all in the stored log, in order.
  std::ifstream in(std::filesystem::path(store.StagePath("simulate", "a1")) / "job.log");
  const std::string log((std::istreambuf_iterator<char>(in)), {});
  EXPECT_LT(log.find(" start simulate a1 first"), log.find("first step 1/3"));
  EXPECT_LT(log.find("first step 3/3"), log.find(" end status ok"));
}

TEST_F(ExecutorTest, NoProgressLinesWhenTheIntervalIsZero) {
  const Store store(Path("store"));
  ExecutorOptions options;
  options.progress_seconds = 0;
  ::testing::internal::CaptureStderr();
  RunStage(Stage::kSimulate, {SlowJob("only", "c3")}, store, options);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err.find("running only"), std::string::npos) << err;
}

// The scheduler commands' runner: output, errors and exit code as the command gave them, and
// a command past its time stopped with everything it started (its process group), whatever
// it does with its output.
TEST_F(ExecutorTest, ACommandIsRunWithItsOutputAndOneThatHangsIsStoppedWithItsChildrenAtItsTimeout) {
  std::string output, errors;
  EXPECT_EQ(RunCommand({"sh", "-c", "echo out; echo err >&2; exit 3"}, &output, &errors, 10), 3);
  EXPECT_EQ(output, "out\n");
  EXPECT_EQ(errors, "err\n");
  EXPECT_EQ(RunCommand({"echo", "a b", "'c'"}, &output, &errors, 10), 0);
  EXPECT_EQ(output, "a b 'c'\n");  // every word quoted: none split or expanded
  const std::string marker = Path("child-ran");
  const std::vector<std::string> hangs = {"sleep 300", "sleep 300 & wait", "exec >/dev/null; sleep 300",
                                          "(sleep 2; touch " + marker + ") & sleep 300"};
  for (const std::string& hang : hangs) {
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(RunCommand({"sh", "-c", hang}, &output, &errors, 0.5), kTimedOut) << hang;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(seconds, 3) << hang;
  }
  std::this_thread::sleep_for(std::chrono::seconds(3));
  EXPECT_FALSE(std::filesystem::exists(marker)) << "a child of the stopped command lived on";
  EXPECT_NE(CommandFailure("sbatch x", kTimedOut, "", 120).find("did not answer within 120 s"), std::string::npos);
}

}  // namespace
}  // namespace grain
