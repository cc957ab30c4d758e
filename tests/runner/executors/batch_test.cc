// The batch executor against a real single-node scheduler: Slurm (scripts/slurm-up.sh, which
// ctest's slurm_up fixture runs) or Grid Engine (scripts/sge-up.sh, the gridengine_up
// fixture), this file compiled once for each (GRAIN_SCHEDULER): results equal to the local
// run's, a requeued train task resuming from its saved state, resubmission, grain status and
// grain cancel, numerical failures. Skipped, with the reason, where the scheduler cannot
// start (not root, not installed).
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "formats/records.h"
#include "tests/runner/study_util.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

const char* const kTiny = testing::kTinySmoke;

// The scheduler under test: its executor's name, the variable ctest's fixture sets (whose
// folder holds scripts/<name>-up.sh's "unavailable" when it cannot start), the id of a task
// in its job.log's start line, and how to requeue a running task with that id (killed and
// queued again, as a preemption or node failure with requeue does).
struct Scheduler {
  std::string name, variable;
  std::regex task;
  std::string (*requeue)(const std::smatch& task);
};
const Scheduler& Tested() {
  static const Scheduler slurm{"slurm", "SLURM_CONF", std::regex(", slurm job (\\d+) "), [](const std::smatch& task) {
                                 // A requeued job waits two minutes to start again; not here.
                                 return "scontrol requeue " + task[1].str() +
                                        " && sleep 1 && scontrol update JobId=" + task[1].str() + " StartTime=now";
                               }};
  static const Scheduler gridengine{"gridengine", "SGE_ROOT", std::regex(", gridengine job (\\d+) \\(task (\\d+)\\)"),
                                    [](const std::smatch& task) {
                                      // Rescheduled: its execd kills the running task and it is queued again (a
                                      // rerunnable job, -r y), as when its host fails; it starts again at the execd's
                                      // next report.
                                      return "qmod -rj " + task[1].str() + "." + task[2].str();
                                    }};
  return std::string(GRAIN_SCHEDULER) == "slurm" ? slurm : gridengine;
}

// The study, and how often --wait asks squeue (the default 30 s is for a real cluster).
std::string SmokeStudy() {
  return std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml --set executor.poll_seconds=0.5";
}

class CommandTest : public testing::TempDirTest {
 protected:
  testing::Outcome Run(const std::string& arguments) const { return testing::RunGrain(arguments, Path("stderr.txt")); }
  // A shell command's stdout.
  static std::string Shell(const std::string& command) {
    std::string out;
    FILE* pipe = popen(command.c_str(), "r");
    char buffer[4096];
    while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) out.append(buffer, n);
    pclose(pipe);
    return out;
  }
};

class GRAIN_TEST_CLASS : public CommandTest {
 protected:
  void SetUp() override {
    CommandTest::SetUp();
    const Scheduler& tested = Tested();
    const char* value = std::getenv(tested.variable.c_str());
    if (value == nullptr)
      GTEST_SKIP() << "no " << tested.name << ": " << tested.variable << " is unset (ctest sets it)";
    // The up script's folder: the configuration, and why the scheduler cannot start if it cannot.
    const fs::path unavailable = fs::path(value).parent_path() / "unavailable";
    if (fs::exists(unavailable))
      GTEST_SKIP() << tested.name << " cannot start here: " << testing::ReadText(unavailable);
    if (!fs::exists(value)) GTEST_SKIP() << "no " << tested.name << ": " << value << " is missing";
  }
  // " --executor <name>"
  static std::string Executor() { return " --executor " + Tested().name; }
  std::string Status(const std::string& study_folder) const { return Run("status " + study_folder).out; }
};

// The row of a stage in `grain status`: its counts.
std::vector<int> StatusRow(const std::string& status, const std::string& stage) {
  std::smatch m;
  const std::regex row("\\n  " + stage + " +(\\d+) +(\\d+) +(\\d+) +(\\d+) +(\\d+) +(\\d+) +(\\d+)");
  if (!std::regex_search(status, m, row)) return {};
  std::vector<int> counts;
  for (size_t i = 1; i < m.size(); ++i) counts.push_back(std::stoi(m[i]));
  return counts;
}

TEST_F(GRAIN_TEST_CLASS, TheSmokeStudyOnTheSchedulerEqualsTheLocalRunAndASecondSubmissionSubmitsNothing) {
  const std::string local = Path("local"), cluster = Path("cluster");
  ASSERT_EQ(Run("--threads 1 run " + SmokeStudy() + " --out " + local + kTiny).exit_code, 0);
  const testing::Outcome submitted = Run("run " + SmokeStudy() + " --out " + cluster + kTiny + Executor() +
                                         " --threads-per-job 1 --wait --log-every 5");
  ASSERT_EQ(submitted.exit_code, 0) << submitted.out << submitted.err;
  EXPECT_NE(submitted.out.find("simulate  job "), std::string::npos) << submitted.out;
  EXPECT_NE(submitted.out.find("submitted 23 tasks in 8 arrays"), std::string::npos) << submitted.out;
  // Every job ran as a batch task (its log linked beside job.log) and every metric equals
  // the local run's at the same thread count per job.
  const StudyRecord record = ReadStudyRecord(cluster + "/studies/smoke");
  for (const auto& model : record.models) {
    EXPECT_TRUE(fs::exists(fs::path(model.train) / (Tested().name + ".log"))) << model.train;
    const std::string log = testing::ReadText(model.train + "/job.log");
    EXPECT_NE(log.find(", " + Tested().name + " job "), std::string::npos) << log;
    EXPECT_NE(log.find("step 5/20 "), std::string::npos) << "the tasks log as --log-every asked: " << log;
  }
  const testing::Outcome compared =
      Run("compare " + local + "/studies/smoke " + cluster + "/studies/smoke --out " + Path("compare"));
  // 56: each of the 3 models' 2 splits has 6 (S_eps, final S_eps, W2, diverged, most leaked,
  // cavity share), the 3 baselines' 2 splits 3 (S_eps, final S_eps, W2), and the plan 2.
  EXPECT_NE(compared.out.find("56 metrics, 0 changed"), std::string::npos) << compared.out;
  const std::string status = Status(cluster + "/studies/smoke");
  EXPECT_EQ(StatusRow(status, "simulate"), (std::vector<int>{9, 9, 0, 0, 0, 0, 0})) << status;
  EXPECT_EQ(StatusRow(status, "render"), (std::vector<int>{4, 4, 0, 0, 0, 0, 0})) << status;
  EXPECT_NE(status.find("report: " + cluster + "/studies/smoke/report.html"), std::string::npos) << status;
  // A second submission of the complete study submits nothing and writes the same report.
  const std::string report = testing::ReadText(cluster + "/studies/smoke/report.html");
  const testing::Outcome again = Run("run " + SmokeStudy() + " --out " + cluster + kTiny + Executor());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("nothing to submit"), std::string::npos) << again.out;
  EXPECT_EQ(testing::ReadJson(cluster + "/studies/smoke/" + Tested().name + "/submissions.json")["submissions"].size(),
            1u);
  EXPECT_EQ(testing::ReadText(cluster + "/studies/smoke/report.html"), report);
}

// Slurm only for now: on Grid Engine, a task marked to run again (qmod -rj) and killed
// stayed "Rq" with "cannot run on host until clean up of a previous run has finished" for
// 50 s to more than 3 minutes here, blocking the array's other tasks, so the test flapped
// (one pass in four); the Grid Engine adaptor passes -r y all the same.
#ifdef GRAIN_WITH_REQUEUE_TEST
TEST_F(GRAIN_TEST_CLASS, ARequeuedTrainTaskResumesFromItsSavedStateAndItsModelEqualsTheUninterruptedOne) {
  // Models of 1,500 steps, their state saved every 100; the first train task is requeued
  // (killed and queued again, as a preemption or node failure with --requeue does) once it
  // saved step 300.
  const std::string study = SmokeStudy() + kTiny + " --set sweep.base.train.steps=1500";
  const std::string cluster = Path("cluster"), local = Path("local");
  const testing::Outcome submitted =
      Run("run " + study + " --out " + cluster + Executor() + " --set sweep.base.train.checkpoint_every=100");
  ASSERT_EQ(submitted.exit_code, 0) << submitted.out << submitted.err;
  const std::string log = testing::WaitForRunningLog(cluster, "train", "saved the training state at step 300", 300);
  ASSERT_FALSE(log.empty()) << Status(cluster + "/studies/smoke");
  // That task's id, from its job.log's start line.
  std::smatch id;
  ASSERT_TRUE(std::regex_search(log, id, Tested().task)) << log;
  Shell(Tested().requeue(id));
  // Resubmitting finds every missing job queued or running: it submits nothing, and waits.
  const testing::Outcome waited =
      Run("run " + study + " --out " + cluster + Executor() + " --set sweep.base.train.checkpoint_every=100 --wait");
  ASSERT_EQ(waited.exit_code, 0) << waited.out << waited.err;
  EXPECT_NE(waited.out.find("nothing new to submit"), std::string::npos) << waited.out;
  const StudyRecord record = ReadStudyRecord(cluster + "/studies/smoke");
  std::string resumed;
  for (const auto& model : record.models) {
    const std::string log = testing::ReadText(model.train + "/job.log");
    if (log.find("restart 1") != std::string::npos) resumed = log;
  }
  // Its job.log holds both attempts: resumed at the last state saved before the requeue,
  // so at most checkpoint_every steps were lost.
  std::smatch step;
  ASSERT_TRUE(std::regex_search(resumed, step, std::regex("resumed from the training state at step (\\d+)")))
      << resumed;
  EXPECT_GE(std::stoi(step[1]), 300) << resumed;
  EXPECT_LT(resumed.find("restart 0"), resumed.find("restart 1")) << resumed;
  // The same models trained here without interruption and without saved states.
  ASSERT_EQ(
      Run("--threads 1 run " + study + " --out " + local + " --set sweep.base.train.checkpoint_every=0").exit_code, 0);
  const StudyRecord reference = ReadStudyRecord(local + "/studies/smoke");
  ASSERT_EQ(reference.models.size(), record.models.size());
  for (size_t m = 0; m < record.models.size(); ++m) {
    std::string why;
    EXPECT_TRUE(testing::SameModel(record.models[m].train, reference.models[m].train, &why))
        << record.models[m].name << ": " << why;
  }
}
#endif  // GRAIN_WITH_REQUEUE_TEST

TEST_F(GRAIN_TEST_CLASS, AFailedSimulateJobIsRecordedAndTheRestOfTheStudyCompletesWithTheReportListingIt) {
  // A speed bound only the trajectory with no cup (sand in free fall) breaks.
  const std::string cluster = Path("cluster");
  const testing::Outcome run = Run("run " + SmokeStudy() + " --out " + cluster + kTiny +
                                   " --set simulator.max_speed=1.0" + Executor() + " --wait");
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  const std::string status = Status(cluster + "/studies/smoke");
  EXPECT_EQ(StatusRow(status, "simulate"), (std::vector<int>{9, 8, 1, 0, 0, 0, 0})) << status;
  EXPECT_EQ(StatusRow(status, "evaluate"), (std::vector<int>{3, 3, 0, 0, 0, 0, 0})) << status;
  EXPECT_NE(status.find("simulate train/00005 no_cup: frame"), std::string::npos) << status;
  const std::string html = testing::ReadText(cluster + "/studies/smoke/report.html");
  EXPECT_NE(html.find("class=\"failures\""), std::string::npos);
  EXPECT_NE(html.find("above max_speed"), std::string::npos);
}

TEST_F(GRAIN_TEST_CLASS, StatusCountsTheQueuedAndRunningTasksAndCancelEmptiesTheQueueLeavingNothingComplete) {
  // Training long enough to be cancelled while it runs.
  const std::string cluster = Path("cluster");
  const std::string study_folder = cluster + "/studies/smoke";
  ASSERT_EQ(Run("run " + SmokeStudy() + " --out " + cluster + kTiny + " --set sweep.base.train.steps=100000" +
                Executor() + " --max-parallel 1")
                .exit_code,
            0);
  ASSERT_FALSE(testing::WaitForRunningLog(cluster, "train", "step 100/100000", 300).empty());
  const std::string running = Status(study_folder);
  // One train task runs (--max-parallel 1), two wait; simulate and dataset are done.
  EXPECT_EQ(StatusRow(running, "simulate"), (std::vector<int>{9, 9, 0, 0, 0, 0, 0})) << running;
  EXPECT_EQ(StatusRow(running, "train"), (std::vector<int>{3, 0, 0, 1, 2, 0, 0})) << running;
  EXPECT_EQ(StatusRow(running, "evaluate"), (std::vector<int>{3, 0, 0, 0, 3, 0, 0})) << running;
  // Its queued tasks rebuild their jobs from the submitted study: a run with other
  // settings (here or on the scheduler) must not replace it under them.
  const testing::Outcome other = Run("--threads 1 run " + SmokeStudy() + " --out " + cluster + kTiny);
  EXPECT_EQ(other.exit_code, 2);
  EXPECT_NE(other.err.find(Tested().name + " tasks of a submission with other settings are queued or running"),
            std::string::npos)
      << other.err;
  const testing::Outcome cancelled = Run("cancel " + study_folder);
  ASSERT_EQ(cancelled.exit_code, 0) << cancelled.err;
  EXPECT_NE(cancelled.out.find("cancelled jobs"), std::string::npos) << cancelled.out;
  std::string after;
  for (int i = 0; i < 100; ++i) {  // scancel's kill takes a moment
    after = Status(study_folder);
    if (StatusRow(after, "train") == std::vector<int>{3, 0, 0, 0, 0, 3, 0}) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(StatusRow(after, "train"), (std::vector<int>{3, 0, 0, 0, 0, 3, 0})) << after;
  EXPECT_NE(after.find("ended without a result"), std::string::npos) << after;
  EXPECT_NE(Run("cancel " + study_folder).out.find("nothing queued or running"), std::string::npos);
}

#ifdef GRAIN_WITH_CLI_TESTS
// Without a cluster: the executor's settings, its dry run and the worker's bad input.
class ExecutorCliTest : public CommandTest {};

TEST_F(ExecutorCliTest, TheDryRunPricesTheSubmissionTasksCoresTimeLimitsAndTheLongestChain) {
  const testing::Outcome dry = Run("run " + SmokeStudy() + " --out " + Path("out") + kTiny +
                                   " --executor slurm --threads-per-job 2 --max-parallel 2 --dry-run");
  ASSERT_EQ(dry.exit_code, 0) << dry.err;
  EXPECT_NE(dry.out.find("simulate    9 tasks x 2 core(s), time limit 10 min"), std::string::npos) << dry.out;
  // 23 tasks of 2 cores at the 10-minute floor: 23 x 2 x 10 / 60 core-hours requested.
  EXPECT_NE(dry.out.find("23 tasks and a report job"), std::string::npos) << dry.out;
  EXPECT_NE(dry.out.find("7.67 core-hours requested"), std::string::npos) << dry.out;
  // The longest chain by time limits: simulate (5 waves of 2), dataset, train (2 waves),
  // evaluate (2), render (2): 12 waves of 10 minutes.
  EXPECT_NE(dry.out.find("at most 2.00 hours by the time limits"), std::string::npos) << dry.out;
  EXPECT_FALSE(fs::exists(Path("out")));
  // A cap on the time limits (a partition's MaxTime): a train job longer than the cap is
  // priced as several attempts, each resuming from the saved state.
  const testing::Outcome capped =
      Run("run " + SmokeStudy() + " --out " + Path("out") + kTiny +
          " --set sweep.base.train.steps=100000000 --executor slurm --max-minutes 60 --dry-run");
  ASSERT_EQ(capped.exit_code, 0) << capped.err;
  EXPECT_NE(capped.out.find("train       3 tasks x 1 core(s), time limit 60 min"), std::string::npos) << capped.out;
  EXPECT_NE(capped.out.find("time limits; submit again after each"), std::string::npos) << capped.out;
  const testing::Outcome below =
      Run("run " + SmokeStudy() + " --out " + Path("out") + " --executor slurm --max-minutes 5 --dry-run");
  EXPECT_EQ(below.exit_code, 2);
  EXPECT_NE(below.err.find("executor.max_minutes 5 is below executor.min_minutes 10"), std::string::npos) << below.err;
}

TEST_F(ExecutorCliTest, TheStudysExecutorSectionIsPrintedWithItsDefaultsAndReadBackAsTheDefaultExecutor) {
  const std::string config = Path("study.yaml");
  ASSERT_EQ(Run("config study --config " + SmokeStudy() +
                " --set executor.kind=slurm --set executor.max_parallel=3 -o " + config)
                .exit_code,
            0);
  const std::string text = testing::ReadText(config);
  EXPECT_NE(text.find("executor:\n  kind: slurm"), std::string::npos) << text;
  EXPECT_NE(text.find("max_parallel: 3"), std::string::npos) << text;
  EXPECT_NE(text.find("time_factor: 3"), std::string::npos) << text;  // a default, with its documentation
  // The section makes Slurm the study's executor: its dry run prices the submission.
  const testing::Outcome dry = Run("run " + config + " --out " + Path("out") + " --dry-run");
  ASSERT_EQ(dry.exit_code, 0) << dry.err;
  EXPECT_NE(dry.out.find("at most 3 tasks of a stage at once"), std::string::npos) << dry.out;
}

TEST_F(ExecutorCliTest, BadExecutorSettingsAndBadJobAddressesAreNamedErrorsWithExitTwo) {
  const testing::Outcome kind = Run("run " + SmokeStudy() + " --out " + Path("out") + " --set executor.kind=pbs");
  EXPECT_EQ(kind.exit_code, 2);
  EXPECT_NE(kind.err.find("executor.kind"), std::string::npos) << kind.err;
  EXPECT_NE(kind.err.find("local, slurm or gridengine"), std::string::npos) << kind.err;
  const testing::Outcome key = Run("run " + SmokeStudy() + " --out " + Path("out") + " --set executor.partitio=x");
  EXPECT_EQ(key.exit_code, 2);
  EXPECT_NE(key.err.find("executor.partitio"), std::string::npos) << key.err;
  const testing::Outcome force =
      Run("run " + SmokeStudy() + " --out " + Path("out") + " --executor slurm --force train");
  EXPECT_EQ(force.exit_code, 2);
  EXPECT_NE(force.err.find("--force with --executor slurm"), std::string::npos) << force.err;
  // Flags of one executor given to the other are refused, not ignored.
  const testing::Outcome wait =
      Run("run " + SmokeStudy() + " --out " + Path("out") + " --wait --account lab --max-parallel 2");
  EXPECT_EQ(wait.exit_code, 2);
  EXPECT_NE(wait.err.find("--wait, --account, --max-parallel: for --executor slurm"), std::string::npos) << wait.err;
  const testing::Outcome jobs = Run("run " + SmokeStudy() + " --out " + Path("out") + " --executor slurm --jobs 2");
  EXPECT_EQ(jobs.exit_code, 2);
  EXPECT_NE(jobs.err.find("--jobs is for the local executor"), std::string::npos) << jobs.err;
  // The worker and status on a folder no run started, and on a job not in the study.
  const testing::Outcome status = Run("status " + Path("nowhere"));
  EXPECT_EQ(status.exit_code, 2);
  EXPECT_NE(status.err.find("no submitted.yaml"), std::string::npos) << status.err;
  ASSERT_EQ(Run("--threads 1 run " + SmokeStudy() + " --out " + Path("out") + kTiny).exit_code, 0);
  const testing::Outcome job = Run("job " + Path("out") + "/studies/smoke train 0123456789abcdef");
  EXPECT_EQ(job.exit_code, 2);
  EXPECT_NE(job.err.find("no such job"), std::string::npos) << job.err;
  const testing::Outcome stage = Run("job " + Path("out") + "/studies/smoke trian 0123456789abcdef");
  EXPECT_EQ(stage.exit_code, 2);
  EXPECT_NE(stage.err.find("its stages: simulate, dataset"), std::string::npos) << stage.err;
  // A local run's status: everything complete, nothing queued.
  const std::string local = Run("status " + Path("out") + "/studies/smoke").out;
  EXPECT_EQ(StatusRow(local, "train"), (std::vector<int>{3, 3, 0, 0, 0, 0, 0})) << local;
  EXPECT_NE(local.find("run here (no batch submission)"), std::string::npos) << local;
}

// The submit command's options and the batch flags: what sbatch would take for the script, or
// what would undo grain's own array and dependencies, is refused by name before anything is
// submitted (the dry run included); a job that cannot resume is not priced as attempts.
TEST_F(ExecutorCliTest, SubmitOptionsThatAreNotOptionsOrRepeatGrainsOwnAndBadBatchFlagsAreNamedErrors) {
  const std::string run = "run " + SmokeStudy() + " --out " + Path("out") + kTiny + " --dry-run ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--executor slurm --sbatch-arg=script.sh", "--sbatch-arg script.sh: not an option of sbatch"},
      {"--executor slurm --sbatch-arg=--array=0-99", "grain sets --array itself"},
      {"--executor slurm --sbatch-arg=--dependency=afterok:1", "grain sets --dependency itself"},
      {"--executor slurm --sbatch-arg=-a3", "grain sets -a itself"},
      {"--executor slurm --sbatch-arg=--mem=4G", "use executor.memory_factor"},
      {"--executor gridengine --qsub-arg=-hold_jid --qsub-arg=1", "grain sets -hold_jid itself"},
      {"--executor gridengine --qsub-arg=-l --qsub-arg=h_vmem=4G --qsub-arg=stray", "stray: not an option of qsub"},
      {"--executor gridengine --qsub-arg=-pe --qsub-arg=smp --qsub-arg=4", "use executor.threads_per_job"},
      {"--executor slurm --set executor.sbatch_args=--wrap=hostname", "executor.sbatch_args --wrap=hostname"},
      {"--executor slurm --time-factor nan", "--time-factor"},
      {"--executor slurm --time-factor inf", "--time-factor"},
      {"--executor ''", "--executor '': an empty value"},
      {"--executor slurm --set executor.command_timeout=0", "executor.command_timeout"},
      // Issue 37: a resource grain requests itself, an abbreviation sbatch expands to one of
      // grain's options, and factors whose arithmetic overflowed (negative core-hours, 512 MB).
      {"--executor gridengine --qsub-arg=-l --qsub-arg=h_rt=100", "grain requests h_rt itself"},
      {"--executor gridengine --qsub-arg=-l --qsub-arg=h_vmem=4G,mf=2G", "grain requests mf itself"},
      {"--executor slurm --sbatch-arg=--arr=0-3", "grain sets --array itself (sbatch takes --arr for it)"},
      {"--executor slurm --sbatch-arg=--depend=afterok:1", "grain sets --dependency itself"},
      {"--executor slurm --time-factor 1e308", "time_factor"},
      {"--executor slurm --set executor.memory_factor=1e300", "memory_factor"},
  };
  for (const auto& [flags, expected] : cases) {
    const testing::Outcome outcome = Run(run + flags);
    EXPECT_EQ(outcome.exit_code, 2) << flags << ": " << outcome.err;
    EXPECT_NE(outcome.err.find(expected), std::string::npos) << flags << ": " << outcome.err;
  }
  // A train job that cannot resume (checkpoint_every 0) and needs more than the cap is refused,
  // not priced as attempts.
  const testing::Outcome train =
      Run(run +
          "--executor slurm --set sweep.base.train.steps=100000000 --set sweep.base.train.checkpoint_every=0 "
          "--max-minutes 60");
  EXPECT_EQ(train.exit_code, 2) << train.err;
  EXPECT_NE(train.err.find("train job"), std::string::npos) << train.err;
  EXPECT_NE(train.err.find("checkpoint_every > 0"), std::string::npos) << train.err;
  const testing::Outcome report = Run("job " + Path("out") + "/studies/smoke report 0123456789abcdef");
  EXPECT_EQ(report.exit_code, 2);
  EXPECT_NE(report.err.find("the report job takes no hash"), std::string::npos) << report.err;
}

// A scheduler command that never answers: grain stops it after executor.command_timeout and
// says which command and how long it waited (a submission is not asked twice).
TEST_F(ExecutorCliTest, ASubmitCommandThatNeverAnswersIsStoppedAndNamedWithItsWait) {
  const std::string bin = Path("bin");
  fs::create_directories(bin);
  for (const char* name : {"sbatch", "squeue", "scancel"}) {
    std::ofstream(bin + "/" + name) << "#!/bin/sh\nsleep 300\n";
    fs::permissions(bin + "/" + name, fs::perms::owner_all);
  }
  const auto start = std::chrono::steady_clock::now();
  const int status =
      std::system(("PATH=" + bin + ":$PATH " + GRAIN_EXECUTABLE + " run " + SmokeStudy() + " --out " + Path("out") +
                   kTiny + " --executor slurm --set executor.command_timeout=2 2>" + Path("err.txt") + " >/dev/null")
                      .c_str());
  testing::Outcome outcome;
  outcome.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  outcome.err = testing::ReadText(Path("err.txt"));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(outcome.exit_code, 2) << outcome.err;
  EXPECT_NE(outcome.err.find("did not answer within 2 s (executor.command_timeout)"), std::string::npos) << outcome.err;
  EXPECT_NE(outcome.err.find("sbatch"), std::string::npos) << outcome.err;
  EXPECT_LT(seconds, 60) << "the command was waited for";
}

#endif  // GRAIN_WITH_CLI_TESTS

}  // namespace
}  // namespace grain
