// `grain job` (one job of a submitted study, by its address: the Slurm executor's worker),
// `grain status` (where a study's jobs stand) and `grain cancel` (its queued and running
// Slurm tasks). docs/architecture.md, "Executors".
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include <CLI/CLI.hpp>
#include <sys/file.h>
#include <sys/wait.h>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/records.h"
#include "runner/commands.h"
#include "runner/executor.h"
#include "runner/slurm.h"
#include "runner/stage_graph.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

struct JobRequest {
  std::string study_folder, stage, hash, attach_log, note;
};

int RunJobCommand(const JobRequest& request) {
  if (request.stage == "report") return FinishSubmittedStudy(request.study_folder);
  const SubmittedStudy submitted(request.study_folder);
  const Store& store = submitted.store;
  const StageGraph& graph = submitted.graph;
  Stage stage = Stage::kSimulate;
  if (!EnumFromString(request.stage, &stage) || !graph.Has(stage)) {
    std::string valid;
    for (Stage present : graph.stages) valid += (valid.empty() ? "" : ", ") + ToString(present);
    throw UserError("job " + request.stage + ": the study has no such stage; its stages: " + valid + ", report");
  }
  const StageJob* job = graph.Job(stage, request.hash);
  if (job == nullptr) {
    throw UserError("job " + request.stage + " " + request.hash + ": no such job in " +
                    SubmittedStudyPath(request.study_folder) +
                    " (was the study submitted again with other settings since?)");
  }
  ExecutorOptions options;
  options.jobs = 1;
  options.threads = ThreadCount();
  options.progress_seconds = 0;
  options.note = request.note;
  options.attach_log = request.attach_log;
  const StageReport report = RunStage(stage, {*job}, store, options);
  for (const std::string& message : report.messages) std::fprintf(stderr, "%s\n", message.c_str());
  // A numerical failure is a result (stored, the stages after go on without it); an error
  // is not, and a nonzero exit keeps the stages that read this job from starting.
  return report.errors > 0 ? 1 : 0;
}

// Whether another process holds the job's claim (a job running now, on this machine or, on
// a filesystem with shared locks, any).
bool Claimed(const Store& store, const std::string& stage, const std::string& hash) {
  const fs::path lock = fs::path(store.root()) / stage / (".lock-" + hash);
  const int fd = open(lock.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = flock(fd, LOCK_SH | LOCK_NB) != 0;
  close(fd);  // releases the shared lock if taken
  return held;
}

int RunStatusCommand(const std::string& study_folder) {
  const SubmittedStudy submitted(study_folder);
  const StudyFile& file = submitted.file;
  const Store& store = submitted.store;
  const StageGraph& graph = submitted.graph;
  const std::map<std::string, SlurmTask> tasks = SubmittedTasks(study_folder);
  std::printf("study %s (%s): %s\n", file.study.name.c_str(), study_folder.c_str(),
              tasks.empty() ? "run here (no Slurm submission)" : "on Slurm");
  std::printf("  %-9s %5s %9s %7s %8s %7s %9s %14s\n", "stage", "jobs", "complete", "failed", "running", "queued",
              "no result", "not submitted");
  std::vector<std::string> failures, ended;
  std::map<std::string, std::vector<std::string>> job_ids;
  for (Stage stage_id : graph.stages) {
    const std::string stage = ToString(stage_id);
    const std::vector<StageJob>& jobs = graph.Of(stage_id);
    int complete = 0, failed = 0, running = 0, queued = 0, no_result = 0, not_submitted = 0;
    for (const StageJob& job : jobs) {
      const std::string folder = JobFolder(store, job);
      if (JobComplete(store, job)) {
        const SummaryHeader header = ReadSummaryHeader((fs::path(folder) / "summary.json").string());
        if (header.ok()) {
          ++complete;
        } else {
          ++failed;
          failures.push_back(stage + " " + job.label + ": " + header.reason);
        }
        continue;
      }
      const auto task = tasks.find(stage + "/" + job.hash);
      if (task == tasks.end()) {
        ++(Claimed(store, stage, job.hash) ? running : not_submitted);
        continue;
      }
      const std::string& state = task->second.state;
      job_ids[stage].push_back(task->second.id);
      if (state == "R" || state == "CG" || state == "CF") {
        ++running;
      } else if (!state.empty()) {
        ++queued;
      } else {
        ++no_result;
        ended.push_back(stage + " " + job.label + " (task " + task->second.id + "; its log, if it started: " +
                        store.root() + "/" + stage + "/.slurm/" + task->second.id + ".log)");
      }
    }
    std::printf("  %-9s %5zu %9d %7d %8d %7d %9d %14d\n", stage.c_str(), jobs.size(), complete, failed, running, queued,
                no_result, not_submitted);
  }
  if (!failures.empty()) {
    std::printf("failed (recorded, the stages after go on without them):\n");
    for (const std::string& line : failures) std::printf("  %s\n", line.c_str());
  }
  if (!ended.empty()) {
    std::printf("ended without a result (killed, out of time, or an error; submit again to redo them):\n");
    for (const std::string& line : ended) std::printf("  %s\n", line.c_str());
  }
  if (!job_ids.empty()) {
    std::printf("slurm tasks:");
    for (const auto& [stage, ids] : job_ids) {
      std::printf(" %s %s%s", stage.c_str(), ids.front().c_str(), ids.size() > 1 ? "..." : "");
    }
    std::printf("\n");
  }
  const fs::path report = fs::path(study_folder) / "report.html";
  std::printf("report: %s\n", fs::exists(report) ? report.string().c_str() : "not written yet");
  return 0;
}

int RunCancelCommand(const std::string& study_folder) {
  LoadSubmittedStudy(study_folder);  // a study folder, or a clear error
  const std::vector<std::string> ids = SubmittedJobIds(study_folder);
  if (ids.empty()) {
    std::printf(
        "%s: no Slurm submission to cancel (a local `grain run` stops with Ctrl-C; what it finished "
        "stays in the store)\n",
        study_folder.c_str());
    return 0;
  }
  const std::vector<std::string> live = LiveJobIds(ids);
  if (live.empty()) {
    std::printf("%s: nothing queued or running\n", study_folder.c_str());
    return 0;
  }
  std::string command = "scancel";
  for (const std::string& id : live) command += " " + id;
  const int status = std::system(command.c_str());
  // A job that ended between squeue and scancel makes scancel complain; what counts is
  // that nothing is left.
  if (status != 0 && !LiveJobIds(ids).empty()) {
    throw UserError("'" + command + "' failed (exit " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                    ")");
  }
  std::printf("cancelled jobs");
  for (const std::string& id : live) std::printf(" %s", id.c_str());
  std::printf(" (what finished stays in the store; submit again to go on)\n");
  return 0;
}

}  // namespace

Command AddJobCommand(CLI::App* app) {
  auto request = std::make_shared<JobRequest>();
  CLI::App* job = app->add_subcommand(
      "job",
      "run one job of a submitted study by its address (what a Slurm task runs); STAGE report writes the "
      "record and report");
  job->add_option("study", request->study_folder, "the study folder, OUT/studies/NAME")->required();
  job->add_option("stage", request->stage,
                  "simulate, dataset, baseline, train, evaluate, plan, execute, render, "
                  "or report")
      ->required();
  job->add_option("hash", request->hash, "the job's hash (its folder in OUT/store/STAGE/)");
  job->add_option("--attach-log", request->attach_log, "a log file to link into the job's folder as slurm.log");
  job->add_option("--note", request->note, "text for the job's start line in job.log");
  return {job, [request] {
            if (request->stage != "report" && request->hash.empty()) {
              throw UserError("job " + request->stage + ": give the job's hash");
            }
            return RunJobCommand(*request);
          }};
}

Command AddStatusCommand(CLI::App* app) {
  auto folder = std::make_shared<std::string>();
  CLI::App* status = app->add_subcommand(
      "status", "per stage, a study's jobs complete, failed, running, queued and not submitted (local or Slurm)");
  status->add_option("study", *folder, "the study folder, OUT/studies/NAME")->required();
  return {status, [folder] { return RunStatusCommand(*folder); }};
}

Command AddCancelCommand(CLI::App* app) {
  auto folder = std::make_shared<std::string>();
  CLI::App* cancel = app->add_subcommand("cancel", "cancel a study's queued and running Slurm tasks");
  cancel->add_option("study", *folder, "the study folder, OUT/studies/NAME")->required();
  return {cancel, [folder] { return RunCancelCommand(*folder); }};
}

}  // namespace grain
