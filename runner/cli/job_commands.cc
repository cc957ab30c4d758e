// `grain job` (one job of a submitted study, by its address: what a batch task runs),
// `grain status` (where a study's jobs stand) and `grain cancel` (its queued and running
// batch tasks), through the executor the study was submitted with. docs/architecture.md, "Executors".
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/records.h"
#include "runner/cli/commands.h"
#include "runner/executors/executor.h"
#include "runner/executors/local.h"
#include "runner/pipeline/stage_graph.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

struct JobRequest {
  std::string study_folder, stage, hash, attach_log, attach_as = "task.log", note;
};

int RunJobCommand(const JobRequest& request) {
  if (request.stage == "report") {
    if (!request.hash.empty()) {
      throw UserError("job report " + request.hash + ": the report job takes no hash (it reads the whole study)");
    }
    return FinishSubmittedStudy(request.study_folder);
  }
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
  options.attach_as = request.attach_as;
  // A job held as records only is asked for by name because a job after it reads its
  // outputs (the submission's JobsToRun): it is done again.
  if (store.Check(ToString(stage), job->hash).state == StoredState::kRecordsOnly) options.redo.insert(job->hash);
  const StageRecord report = RunStage(stage, {*job}, store, options);
  for (const std::string& message : report.messages) std::fprintf(stderr, "%s\n", message.c_str());
  // A numerical failure is a result (stored, the stages after go on without it); an error
  // is not, and a nonzero exit keeps the stages that read this job from starting.
  return report.errors > 0 ? 1 : 0;
}

// The counts are of the last submitted run's config; when a later run was killed (or is
// still going) with other settings, the finished run's config, whose results run.json and
// the report hold, is another: said, so that they are not taken for the finished run's.
void PrintUnfinishedConfigNote(const std::string& study_folder) {
  const fs::path finished = fs::path(study_folder) / "study.yaml";
  if (fs::is_regular_file(finished) &&
      ReadWholeFile(finished.string()) != ReadWholeFile(SubmittedStudyPath(study_folder))) {
    std::printf(
        "  (the jobs of the last run started, with the config in submitted.yaml; it has not finished (killed, or "
        "still running), and the last finished run, whose results run.json and the report hold, had the config "
        "in study.yaml)\n");
  }
}

int RunStatusCommand(const std::string& study_folder) {
  const SubmittedStudy submitted(study_folder);
  const StudyFile& file = submitted.file;
  const Store& store = submitted.store;
  const StageGraph& graph = submitted.graph;
  const std::unique_ptr<Executor> executor = SubmittedExecutor(study_folder);
  const std::map<std::string, QueuedTask> tasks = executor->Status(study_folder, graph, store);
  const bool batch = executor->Name() != "local";
  std::printf("study %s (%s): %s\n", file.study.name.c_str(), study_folder.c_str(),
              batch ? ("on " + executor->Name()).c_str() : "run here (no batch submission)");
  PrintUnfinishedConfigNote(study_folder);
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
      // A job no batch task holds may run here all the same (a `grain run` holds its claim).
      if (task == tasks.end()) {
        ++(Claimed(store, job) ? running : not_submitted);
        continue;
      }
      if (batch) job_ids[stage].push_back(task->second.id);
      switch (task->second.state) {
        case QueueState::kRunning:
          ++running;
          break;
        case QueueState::kQueued:
          ++queued;
          break;
        case QueueState::kGone:
          ++no_result;
          ended.push_back(stage + " " + job.label + " (task " + task->second.id +
                          "; its log, if it started: " + task->second.log + ")");
          break;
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
    std::printf("%s tasks:", executor->Name().c_str());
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
  return SubmittedExecutor(study_folder)->Cancel(study_folder);
}

}  // namespace

Command AddJobCommand(CLI::App* app) {
  auto request = std::make_shared<JobRequest>();
  CLI::App* job = app->add_subcommand(
      "job",
      "run one job of a submitted study by its address (what a batch task runs); STAGE report writes the "
      "record and report");
  job->add_option("study", request->study_folder, "the study folder, OUT/studies/NAME")->required();
  job->add_option("stage", request->stage, StageList() + ", or report")->required();
  job->add_option("hash", request->hash, "the job's hash (its folder in OUT/store/STAGE/)");
  job->add_option("--attach-log", request->attach_log, "a log file to link into the job's folder (a batch task's own)");
  job->add_option("--attach-as", request->attach_as, "the name it is linked under (default task.log)");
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
      "status",
      "per stage, a study's jobs complete, failed, running, queued and not submitted (local or a batch scheduler)");
  status->add_option("study", *folder, "the study folder, OUT/studies/NAME")->required();
  return {status, [folder] { return RunStatusCommand(*folder); }};
}

Command AddCancelCommand(CLI::App* app) {
  auto folder = std::make_shared<std::string>();
  CLI::App* cancel = app->add_subcommand("cancel", "cancel a study's queued and running batch tasks");
  cancel->add_option("study", *folder, "the study folder, OUT/studies/NAME")->required();
  return {cancel, [folder] { return RunCancelCommand(*folder); }};
}

}  // namespace grain
