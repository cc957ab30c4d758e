#include "runner/cli/run_command.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/store.h"
#include "runner/cli/commands.h"
#include "runner/executors/executor.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/provenance.h"
#include "runner/pipeline/stage_graph.h"
#include "runner/pipeline/stages.h"
#include "runner/pipeline/study_config.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

// --out must be a folder this process can write: said at once, before any work.
void RequireWritableOut(const std::string& out) {
  std::error_code error;
  if (fs::exists(out, error) && !fs::is_directory(out, error)) {
    throw UserError("--out " + out + ": is a file; give a folder (it will hold store/ and studies/)");
  }
  fs::create_directories(fs::path(out) / "store", error);
  if (error) throw UserError("--out " + out + ": cannot create " + out + "/store: " + error.message());
  if (access((fs::path(out) / "store").c_str(), W_OK) != 0) {
    throw UserError("--out " + out + ": cannot write into it: " + std::strerror(errno));
  }
}

// --dry-run: per stage, its jobs, how many the store holds, and the work left.
void PrintDryRun(const RunRequest& request, const StudyConfig& study, const StageGraph& graph, const Store& store,
                 int jobs) {
  std::printf("study %s: %s\n", study.name.c_str(), request.study_path.c_str());
  double wall = 0, core_seconds = 0;
  const WorkList work = JobsToRun(graph, store, request.force);
  std::vector<std::string> notes;
  for (Stage stage : graph.stages) {
    const std::vector<StageJob>& stage_jobs = graph.Of(stage);
    int complete = 0;
    double remaining = 0;
    for (const StageJob& job : stage_jobs) {
      if (!work.Runs(stage, job.hash)) {
        ++complete;
        continue;
      }
      remaining += job.estimate_seconds;
      const WorkList::Entry& entry = work.jobs[static_cast<size_t>(stage)].at(job.hash);
      if (entry.stored.state == StoredState::kDamaged) {
        notes.push_back(ToString(stage) + " " + job.label + ": damaged in the store (" + entry.stored.why +
                        "): set aside and redone when run");
      } else if (entry.needed_outputs) {
        notes.push_back(ToString(stage) + " " + job.label + ": the store holds its records only (" + entry.stored.why +
                        "), and a job that runs reads its outputs: redone");
      }
    }
    const double stage_wall = remaining / std::max<size_t>(1, std::min<size_t>(jobs, stage_jobs.size()));
    std::printf("  %-9s %3zu jobs, %3d in the store, about %.0f s of work left on %d jobs at once\n",
                ToString(stage).c_str(), stage_jobs.size(), complete, stage_wall, jobs);
    wall += stage_wall;
    core_seconds += remaining;
  }
  // Estimates are seconds on one core per job; a stage's jobs share the cores evenly.
  std::printf("  total     about %.2f hours of wall time on %d jobs at once, %.2f core-hours of work\n", wall / 3600,
              jobs, core_seconds / 3600);
  for (const std::string& note : notes) std::printf("  %s\n", note.c_str());
}

}  // namespace

namespace {

// The executor as the study's executor: section says, with the command line's flags over it.
ExecutorConfig ResolvedExecutor(const StudyFile& file, const RunRequest& request) {
  ExecutorConfig config = file.executor;
  const ExecutorFlags& f = request.executor;
  if (!f.kind.empty() && !EnumFromString(f.kind, &config.kind)) {
    throw UserError("--executor " + f.kind + ": unknown executor; valid executors: " + EnumChoices<ExecutorKind>());
  }
  if (!f.partition.empty()) config.partition = f.partition;
  if (!f.account.empty()) config.account = f.account;
  if (f.max_parallel >= 0) config.max_parallel = f.max_parallel;
  if (f.time_factor > 0) config.time_factor = f.time_factor;
  if (f.threads_per_job > 0) config.threads_per_job = f.threads_per_job;
  if (f.max_minutes >= 0) config.max_minutes = f.max_minutes;
  if (f.no_requeue) config.requeue = false;
  std::string why;
  if (!config.IsValid(&why)) throw UserError(request.study_path + ": executor: " + why);
  if (config.max_minutes > 0 && config.max_minutes < config.min_minutes) {
    throw UserError(request.study_path + ": executor.max_minutes " + std::to_string(config.max_minutes) +
                    " is below executor.min_minutes " + std::to_string(config.min_minutes) +
                    "; give a cap of at least the floor");
  }
  if (config.kind == ExecutorKind::kLocal) {
    std::string given;
    const auto flag = [&given](bool set, const char* name) {
      if (set) given += (given.empty() ? "" : ", ") + std::string(name);
    };
    flag(request.wait, "--wait");
    flag(!f.partition.empty(), "--partition");
    flag(!f.account.empty(), "--account");
    flag(f.max_parallel >= 0, "--max-parallel");
    flag(f.time_factor > 0, "--time-factor");
    flag(f.max_minutes >= 0, "--max-minutes");
    flag(f.threads_per_job > 0, "--threads-per-job");
    flag(!f.sbatch_args.empty(), "--sbatch-arg");
    flag(f.no_requeue, "--no-requeue");
    if (!given.empty()) {
      throw UserError(given +
                      ": for --executor slurm or gridengine (a batch scheduler; the local executor takes --jobs and "
                      "--threads)");
    }
  }
  if (config.kind != ExecutorKind::kLocal && request.jobs > 0) {
    throw UserError("--jobs is for the local executor; on " + ToString(config.kind) +
                    " --max-parallel N limits a stage's tasks at once and --threads-per-job T gives each its cores");
  }
  if (config.kind != ExecutorKind::kLocal && !request.force.empty()) {
    throw UserError("--force with --executor " + ToString(config.kind) +
                    ": redo the stage with the local executor, or remove its folders from the store and submit again");
  }
  return config;
}

// Tasks of an earlier batch submission that are still queued or running rebuild their jobs
// from submitted.yaml: a run with other settings must not replace it under them.
void RequireNoOtherSubmission(const StudyFile& file, const std::string& study_folder, const Store& store) {
  const std::string path = SubmittedStudyPath(study_folder);
  if (!fs::is_regular_file(path) || ReadWholeFile(path) == StudyFileYaml(file)) return;
  const std::unique_ptr<Executor> submitted = SubmittedExecutor(study_folder);
  if (submitted->Name() == "local") return;
  const StageGraph graph = BuildStageGraph(LoadSubmittedStudy(study_folder), store, 100);
  for (const auto& [key, task] : submitted->Status(study_folder, graph, store)) {
    if (task.state != QueueState::kGone) {
      throw UserError(study_folder + ": " + submitted->Name() +
                      " tasks of a submission with other settings are queued or running (task " + task.id +
                      ", `grain status " + study_folder + "`); wait for them, or `grain cancel " + study_folder +
                      "`, before running the study with these");
    }
  }
}

}  // namespace

int RunStudy(const RunRequest& request) {
  for (const std::string& stage : request.force) {
    Stage known;
    if (!EnumFromString(stage, &known)) {
      throw UserError("--force " + stage + ": unknown stage; valid stages: " + StageList());
    }
  }
  const StudyFile file = LoadStudy(request.study_path, request.sets);
  const ExecutorConfig executor = ResolvedExecutor(file, request);
  ValidateStudy(file, request.study_path);
  if (!request.dry_run) RequireWritableOut(request.out);
  // Absolute here; run.json stores them relative to the out folder (formats/records.h).
  const std::string out = fs::absolute(request.out).lexically_normal().string();
  const Store store((fs::path(out) / "store").string());
  const StageGraph graph = BuildStageGraph(file, store, request.log_every);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs = request.jobs > 0 ? request.jobs : cores;
  const std::unique_ptr<Executor> executor_impl = MakeExecutor(executor);
  executor_impl->RequireOptions(request.executor.sbatch_args);
  if (request.dry_run) {
    PrintDryRun(request, file.study, graph, store, jobs);
    executor_impl->Cost(file, graph, store);
    return 0;
  }
  const fs::path study_folder = fs::path(out) / "studies" / file.study.name;
  const bool batch = executor.kind != ExecutorKind::kLocal;
  executor_impl->RequireUsable();
  RequireNoOtherSubmission(file, study_folder.string(), store);
  // The study as submitted, before any job: what `grain job` and `grain status` read.
  WriteSubmittedStudy(file, graph, store, study_folder.string(), request.study_path, request.sets,
                      batch ? executor.threads_per_job : request.threads, request.log_every);
  Submission submission;
  submission.file = &file;
  submission.graph = &graph;
  submission.store = &store;
  submission.out = out;
  submission.config = request.study_path;
  submission.sets = request.sets;
  submission.force = request.force;
  submission.jobs = jobs;
  submission.threads = request.threads;
  submission.wait = request.wait;
  submission.extra = request.executor.sbatch_args;
  return executor_impl->Submit(submission);
}

Command AddRunCommand(CLI::App* app) {
  auto request = std::make_shared<RunRequest>();
  CLI::App* run = app->add_subcommand("run", "run a study: " + StageList() + " (cached stages)");
  run->add_option("study", request->study_path, "the study YAML, e.g. configs/smoke.yaml")->required();
  run->add_option("--out", request->out, "output folder holding store/ and studies/ (default out)");
  run->add_option("--jobs", request->jobs, "jobs at once (default: the number of cores)")->check(CLI::Range(1, 1024));
  run->add_option("--set", request->sets, "override a study key: --set simulator.dx=0.01")
      ->type_name("KEY=VALUE")
      ->take_all();
  run->add_flag("--dry-run", request->dry_run, "print the stage graph, what is stored and an estimate");
  run->add_option("--force", request->force,
                  "redo the jobs of this stage and the stages after it (" + StageList() + ")");
  run->add_option("--log-every", request->log_every,
                  "train jobs write step, loss, rate, steps/s and ETA to job.log every N steps (default 100)")
      ->check(CLI::Range(1, 1 << 30));
  ExecutorFlags& f = request->executor;
  run->add_option("--executor", f.kind,
                  "local (this machine, the default), slurm (sbatch arrays) or gridengine (qsub -t arrays); over "
                  "the study's executor: section");
  run->add_option("--partition", f.partition, "batch: the partition (Slurm) or queue (Grid Engine)");
  run->add_option("--account", f.account, "batch: the account (Slurm) or project (Grid Engine)");
  run->add_option("--max-parallel", f.max_parallel, "batch: a stage's tasks running at once (0: no limit)")
      ->check(CLI::Range(0, 1 << 20));
  run->add_option("--time-factor", f.time_factor, "batch: each task's time limit is its estimate x F (default 3)")
      ->check(CLI::Validator(
          [](std::string& text) {
            // CLI::PositiveNumber lets NaN through (no comparison with it fails).
            char* end = nullptr;
            const double value = std::strtod(text.c_str(), &end);
            return end != text.c_str() && *end == '\0' && std::isfinite(value) && value > 0
                       ? std::string()
                       : "a finite number > 0, not " + text;
          },
          "NUMBER > 0"));
  run->add_option("--max-minutes", f.max_minutes,
                  "batch: cap each task's time limit (a partition's MaxTime); longer train jobs resume across "
                  "submissions")
      ->check(CLI::Range(0, 1 << 30));
  run->add_option("--threads-per-job", f.threads_per_job, "batch: cores per task and threads per job (default 1)")
      ->check(CLI::Range(1, 1024));
  run->add_option("--sbatch-arg,--qsub-arg", f.sbatch_args,
                  "batch: one more option of the submit command, e.g. --sbatch-arg=--qos=long")
      ->take_all();
  run->add_flag("--no-requeue", f.no_requeue, "batch: a task killed by a node failure or preemption is not run again");
  run->add_flag("--wait", request->wait,
                "batch: return when every task has left the queue (read every executor.poll_seconds, 30 s)");
  return {run, [request] {
            request->threads = ThreadCount();
            return RunStudy(*request);
          }};
}

}  // namespace grain
