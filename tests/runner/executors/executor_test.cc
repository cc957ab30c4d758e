#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sys/stat.h>

#include "runner/executors/gridengine.h"
#include "runner/executors/local.h"
#include "runner/executors/scheduler.h"
#include "runner/executors/slurm.h"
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

// Issue 37: a queue command's output grain cannot read is an error, never an empty queue
// (`grain status` would advise submitting again, and running tasks would run twice); a
// command's failure quotes a megabyte of output by its ends only.
TEST_F(ExecutorTest, AQueueThatCannotBeReadIsAnErrorNotAnEmptyQueueAndHugeOutputIsQuotedByItsEnds) {
  const std::string bin = Path("bin");
  std::filesystem::create_directories(bin);
  const auto script = [&bin](const std::string& name, const std::string& body) {
    std::ofstream(bin + "/" + name) << "#!/bin/sh\n" << body << "\n";
    chmod((bin + "/" + name).c_str(), 0755);
  };
  const std::string path = std::getenv("PATH");
  setenv("PATH", (bin + ":" + path).c_str(), 1);
  const std::unique_ptr<Scheduler> slurm = MakeSlurmScheduler();
  const std::unique_ptr<Scheduler> sge = MakeGridEngineScheduler();
  // What each reads right: two tasks, one running and one pending; an empty queue.
  script("squeue", "echo '41_0 R'; echo '41_1 PD'");
  EXPECT_EQ(slurm->Queue().size(), 2u);
  script("squeue", "true");
  EXPECT_TRUE(slurm->Queue().empty());
  script("qstat", "echo \"<?xml version='1.0'?><job_info><queue_info></queue_info><job_info></job_info></job_info>\"");
  EXPECT_TRUE(sge->Queue().empty());
  const std::vector<std::pair<std::string, std::string>> garbage = {
      {"echo 'Welcome to the cluster!'", "not \"<job id> <state>\""},
      {"echo '41_0 RUNNING'", "41_0 RUNNING"},
      {"echo '41_0 R extra'", "41_0 R extra"},
      {"echo 'slurm_load_jobs error: Socket timed out'", "Socket timed out"},
  };
  for (const auto& [body, expected] : garbage) {
    script("squeue", body);
    try {
      slurm->Queue();
      ADD_FAILURE() << "read as a queue: " << body;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("is not taken for empty"), std::string::npos) << e.what();
    }
  }
  for (const std::string& body : {std::string("echo 'qstat: service unavailable'"),
                                  std::string("echo '<job_info><job_list><JB_job_number>7</JB_job_number>'")}) {
    script("qstat", body);
    EXPECT_THROW(sge->Queue(), UserError) << body;
  }
  // A failing query that prints 2 MB: the message holds its start, its end and the count.
  script("squeue", "yes x | head -c 2000000; printf '\\\\000'; echo; echo THE-END; exit 1");
  try {
    slurm->Queue();
    ADD_FAILURE() << "a failing squeue was read";
  } catch (const UserError& e) {
    const std::string message = e.what();
    EXPECT_LT(message.size(), 2000u);
    EXPECT_NE(message.find("THE-END"), std::string::npos) << message.substr(0, 200);
    EXPECT_NE(message.find("bytes left out"), std::string::npos) << message.substr(0, 200);
  }
  setenv("PATH", path.c_str(), 1);
}

}  // namespace
}  // namespace grain
