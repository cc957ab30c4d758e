#include "runner/executors/batch.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/fields.h"
#include "common/timestamp.h"
#include "formats/atomic_file.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

std::string SubmissionsPath(const std::string& study_folder, const std::string& scheduler) {
  return (fs::path(study_folder) / scheduler / "submissions.json").string();
}

nlohmann::json ReadSubmissions(const std::string& study_folder, const std::string& scheduler) {
  const std::string path = SubmissionsPath(study_folder, scheduler);
  if (!fs::is_regular_file(path)) return nlohmann::json::array();
  try {
    return nlohmann::json::parse(ReadWholeFile(path)).at("submissions");
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not grain's record of " + scheduler + " submissions: " + e.what());
  }
}

// A task's time limit in minutes and memory in MB, from the stage's jobs.
struct TaskLimits {
  int minutes = 0;
  long long memory_mb = 0;
  double estimate_seconds = 0;  // the stage's largest job estimate (one core)
  int attempts = 1;             // time limits the longest job needs (max_minutes caps each)
};

// For a stage whose longest job needs more than max_minutes: how many submissions it takes.
std::string AttemptsNote(const TaskLimits& limits) {
  if (limits.attempts <= 1) return "";
  return " (max_minutes: the longest job needs about " + std::to_string(limits.attempts) +
         " time limits; submit again after each, and a train job resumes from its saved state)";
}

TaskLimits LimitsOf(const StudyConfig& study, Stage stage, const std::vector<const StageJob*>& jobs,
                    const ExecutorConfig& config) {
  TaskLimits limits;
  for (const StageJob* job : jobs) limits.estimate_seconds = std::max(limits.estimate_seconds, job->estimate_seconds);
  const double wanted = std::ceil(limits.estimate_seconds * config.time_factor / 60);
  limits.minutes = static_cast<int>(std::min<double>(std::max<double>(config.min_minutes, wanted), 1 << 30));
  if (config.max_minutes > 0 && limits.minutes > config.max_minutes) {
    // Only a job that resumes from its saved state can run in attempts; one that cannot must
    // fit in one time limit by its estimate (the margin of time_factor is then cut).
    double resumable = 0;
    for (const StageJob* job : jobs) {
      if (job->resumable) {
        resumable = std::max(resumable, job->estimate_seconds);
      } else if (const double needed = std::ceil(job->estimate_seconds / 60); needed > config.max_minutes) {
        throw UserError("executor.max_minutes " + std::to_string(config.max_minutes) + ": " + ToString(stage) +
                        " job " + job->label + " needs about " + FormatNumber(needed) +
                        " min by its estimate and cannot resume across time limits (only train jobs with "
                        "train.checkpoint_every > 0 can); give at least " +
                        FormatNumber(needed) + " (--max-minutes), or 0 for no cap");
      }
    }
    const double attempts = std::ceil(std::ceil(resumable * config.time_factor / 60) / config.max_minutes);
    limits.attempts = static_cast<int>(std::min<double>(std::max(1.0, attempts), 1 << 30));
    limits.minutes = config.max_minutes;
  }
  // Clamped before the cast (a double past 2^63 has no long long): 1e9 MB is no node's.
  limits.memory_mb =
      std::max<long long>(512, static_cast<long long>(std::min(
                                   1e9, std::ceil(JobMemoryBytes(study, stage) * config.memory_factor / (1 << 20)))));
  return limits;
}

// The jobs of a stage a submission sends: those the run does (JobsToRun: not stored, damaged,
// or held as records only with outputs a job that runs reads), and not queued or running
// from an earlier submission.
std::vector<const StageJob*> ToSubmit(const std::vector<StageJob>& jobs, const WorkList& work,
                                      const std::map<std::string, QueuedTask>& earlier) {
  std::vector<const StageJob*> out;
  for (const StageJob& job : jobs) {
    if (!work.Runs(job.stage, job.hash)) continue;
    const auto it = earlier.find(ToString(job.stage) + "/" + job.hash);
    if (it != earlier.end() && it->second.state != QueueState::kGone) continue;
    out.push_back(&job);
  }
  return out;
}

// Per stage, the arrays of earlier submissions with a task still queued or running.
std::map<std::string, std::set<std::string>> LiveArrays(const std::map<std::string, QueuedTask>& tasks) {
  std::map<std::string, std::set<std::string>> live;
  for (const auto& [key, task] : tasks) {
    if (task.state != QueueState::kGone) live[task.stage].insert(task.id.substr(0, task.id.find('_')));
  }
  return live;
}

// ", afterok:1:2 and afterany:3": what a stage's array waits for, for its submission line.
std::string WaitsText(const ScheduledJob& job) {
  std::string waits;
  for (const auto& [kind, ids] : {std::pair{"afterok", &job.after_ok}, std::pair{"afterany", &job.after_any}}) {
    if (ids->empty()) continue;
    waits += std::string(waits.empty() ? ", " : " and ") + kind;
    for (const std::string& after : *ids) waits += ":" + after;
  }
  return waits;
}

std::string SelfExecutable() {
  std::error_code error;
  const fs::path self = fs::read_symlink("/proc/self/exe", error);
  if (error) throw UserError("cannot find the grain executable for the batch tasks: " + error.message());
  return self.string();
}

class BatchExecutor final : public Executor {
 public:
  // The study's extra options are checked here, the command line's by RequireOptions.
  BatchExecutor(std::unique_ptr<Scheduler> scheduler, const ExecutorConfig& config)
      : scheduler_(std::move(scheduler)), config_(config) {
    scheduler_->SetCommandTimeout(config.command_timeout);
    scheduler_->RequireExtraOptions(Words(config.sbatch_args), "executor.sbatch_args");
  }
  void RequireOptions(const std::vector<std::string>& extra) const override {
    scheduler_->RequireExtraOptions(extra, "--" + scheduler_->SubmitCommand() + "-arg");  // its own flag
  }

  std::string Name() const override { return scheduler_->Name(); }
  void RequireUsable() const override { scheduler_->RequireCommands(); }

  std::map<std::string, QueuedTask> Status(const std::string& study_folder, const StageGraph& /*graph*/,
                                           const Store& store) const override {
    return Tasks(study_folder, store.root());
  }

  int Cancel(const std::string& study_folder) const override;
  void Cost(const StudyFile& file, const StageGraph& graph, const Store& store) const override;
  int Submit(const Submission& submission) override;

 private:
  // Per task of every submission recorded in `study_folder`, the latest submission's, with
  // its state in the queue (kGone for one no longer there).
  std::map<std::string, QueuedTask> Tasks(const std::string& study_folder, const std::string& store_root) const;
  // The job ids of every submission (arrays and report jobs).
  std::vector<std::string> JobIds(const std::string& study_folder) const;
  // Of those, the ones the queue still shows.
  std::vector<std::string> LiveJobIds(const std::vector<std::string>& ids) const;
  // submissions.json: the earlier `submissions` and the latest.
  void SaveSubmissions(const std::filesystem::path& study_folder, nlohmann::json submissions,
                       const nlohmann::json& latest) const;
  // A stage's array of `tasks` tasks running `script`, with the study's limits (no waits yet).
  ScheduledJob StageArray(const std::string& name, const std::filesystem::path& script, int tasks,
                          const TaskLimits& limits, const std::filesystem::path& logs, const std::string& out) const;
  // A stage's task script at `path`: the array's hashes, each task running `grain job` on its own.
  void WriteTaskScript(const std::filesystem::path& path, const std::string& title,
                       const std::filesystem::path& study_folder, const std::string& stage,
                       const std::vector<std::string>& hashes, const std::filesystem::path& logs) const;
  // The submission's last job, after every task in `after`: the record and the report.
  std::string SubmitReportJob(const std::string& study, const std::filesystem::path& study_folder, int number,
                              const std::vector<std::string>& after, const Submission& submission) const;
  // --wait: until none of the study's jobs is in the queue; 0 when every job has its result
  // and this submission's report was written.
  int AwaitAll(const StageGraph& graph, const Store& store, const std::filesystem::path& study_folder,
               std::filesystem::file_time_type submitted_at) const;

  std::unique_ptr<Scheduler> scheduler_;
  ExecutorConfig config_;
};

std::map<std::string, QueuedTask> BatchExecutor::Tasks(const std::string& study_folder,
                                                       const std::string& store_root) const {
  const nlohmann::json submissions = ReadSubmissions(study_folder, Name());
  std::map<std::string, QueuedTask> tasks;
  if (submissions.empty()) return tasks;
  for (const nlohmann::json& submission : submissions) {
    for (const nlohmann::json& stage : submission.at("stages")) {
      const std::string name = stage.at("stage"), job = stage.at("job");
      const std::vector<std::string> hashes = stage.at("hashes");
      for (size_t i = 0; i < hashes.size(); ++i) {
        const std::string id = job + "_" + std::to_string(i);
        tasks[name + "/" + hashes[i]] = {
            name, hashes[i], id, QueueState::kGone,
            (fs::path(store_root) / name / ("." + Name()) / scheduler_->TaskLogName(id)).string()};
      }
    }
  }
  const std::map<std::string, QueueState> states = scheduler_->Queue();
  for (auto& [key, task] : tasks) {
    const auto it = states.find(task.id);
    if (it != states.end()) task.state = it->second;
  }
  return tasks;
}

std::vector<std::string> BatchExecutor::JobIds(const std::string& study_folder) const {
  std::vector<std::string> ids;
  for (const nlohmann::json& submission : ReadSubmissions(study_folder, Name())) {
    for (const nlohmann::json& stage : submission.at("stages")) ids.push_back(stage.at("job"));
    if (submission.contains("report_job")) ids.push_back(submission.at("report_job"));
  }
  return ids;
}

std::vector<std::string> BatchExecutor::LiveJobIds(const std::vector<std::string>& ids) const {
  if (ids.empty()) return {};
  std::set<std::string> live;
  for (const auto& [id, state] : scheduler_->Queue()) {
    const std::string job = id.substr(0, id.find('_'));
    if (std::find(ids.begin(), ids.end(), job) != ids.end()) live.insert(job);
  }
  return {live.begin(), live.end()};
}

int BatchExecutor::Cancel(const std::string& study_folder) const {
  const std::vector<std::string> ids = JobIds(study_folder);
  const std::vector<std::string> live = LiveJobIds(ids);
  if (live.empty()) {
    std::printf("%s: nothing queued or running\n", study_folder.c_str());
    return 0;
  }
  scheduler_->Cancel(live);
  std::printf("cancelled jobs");
  for (const std::string& id : live) std::printf(" %s", id.c_str());
  std::printf(" (what finished stays in the store; submit again to go on)\n");
  return 0;
}

void BatchExecutor::Cost(const StudyFile& file, const StageGraph& graph, const Store& store) const {
  const ExecutorConfig& config = config_;
  std::printf(
      "  on %s (%d core(s) per task, time limit %.3g x the estimate and at least %d min, at most %s tasks of "
      "a stage at once):\n",
      Name().c_str(), config.threads_per_job, config.time_factor, config.min_minutes,
      config.max_parallel > 0 ? std::to_string(config.max_parallel).c_str() : "all");
  std::map<Stage, double> finish_estimate, finish_limit;  // the longest chain ending at each stage
  int tasks = 0;
  double requested = 0, estimated = 0;
  const WorkList work = JobsToRun(graph, store);
  for (Stage stage : graph.stages) {
    const std::vector<const StageJob*> submit = ToSubmit(graph.Of(stage), work, {});
    double start_estimate = 0, start_limit = 0;
    for (Stage input : SpecOf(stage).inputs) {
      start_estimate = std::max(start_estimate, finish_estimate[input]);
      start_limit = std::max(start_limit, finish_limit[input]);
    }
    finish_estimate[stage] = start_estimate;
    finish_limit[stage] = start_limit;
    if (submit.empty()) {
      std::printf("    %-9s nothing to submit\n", ToString(stage).c_str());
      continue;
    }
    const TaskLimits limits = LimitsOf(file.study, stage, submit, config);
    const int n = static_cast<int>(submit.size());
    const double waves = config.max_parallel > 0 ? std::ceil(static_cast<double>(n) / config.max_parallel) : 1;
    finish_estimate[stage] += waves * limits.estimate_seconds / 3600;
    finish_limit[stage] += waves * limits.attempts * limits.minutes / 60.0;
    double work = 0;
    for (const StageJob* job : submit) work += job->estimate_seconds;
    tasks += n;
    // In double from the first factor: the product of four ints can pass 2^31.
    requested += static_cast<double>(n) * config.threads_per_job * limits.attempts * limits.minutes / 60.0;
    estimated += work / 3600;
    std::printf("    %-9s %3d tasks x %d core(s), time limit %d min, memory %lld MB%s\n", ToString(stage).c_str(), n,
                config.threads_per_job, limits.minutes, limits.memory_mb, AttemptsNote(limits).c_str());
  }
  double chain_estimate = 0, chain_limit = 0;
  for (const auto& [stage, hours] : finish_estimate) chain_estimate = std::max(chain_estimate, hours);
  for (const auto& [stage, hours] : finish_limit) chain_limit = std::max(chain_limit, hours);
  std::printf(
      "    total     %d tasks and a report job; %.2f core-hours of work estimated, %.2f core-hours "
      "requested (time limits)\n",
      tasks, estimated, requested);
  std::printf(
      "    longest chain of dependent stages: about %.2f hours by the estimates, at most %.2f hours by "
      "the time limits (queue waits not counted)\n",
      chain_estimate, chain_limit);
}

int BatchExecutor::Submit(const Submission& submission) {
  const StudyFile& file = *submission.file;
  const StageGraph& graph = *submission.graph;
  const Store& store = *submission.store;
  const ExecutorConfig& config = config_;
  RequireUsable();
  const auto start = std::chrono::steady_clock::now();
  const fs::file_time_type submitted_at = fs::file_time_type::clock::now();
  const fs::path study_folder = fs::path(submission.out) / "studies" / file.study.name;
  const fs::path files = study_folder / Name();
  fs::create_directories(files);
  const std::map<std::string, QueuedTask> earlier = Tasks(study_folder.string(), store.root());
  const nlohmann::json submissions = ReadSubmissions(study_folder.string(), Name());
  const int number = static_cast<int>(submissions.size()) + 1;
  // Per stage, the arrays its dependents wait for: this submission's (afterok: a task that
  // errored stops the stages that read it) and earlier ones still queued or running
  // (afterany: such an array may hold a task that already ended without its result, and
  // what its dependents lack makes them errors, not results).
  std::map<std::string, std::set<std::string>> awaited, awaited_earlier = LiveArrays(earlier);
  nlohmann::json record = {{"time", UtcTimestamp()}, {"stages", nlohmann::json::array()}};
  // Recorded after every submission, so that one failing half-way leaves what it sent
  // known to `grain status`, `grain cancel` and the next submission.
  const auto save = [&] { SaveSubmissions(study_folder, submissions, record); };
  int submitted_tasks = 0;
  std::vector<std::string> all;
  const WorkList work = JobsToRun(graph, store);
  for (Stage stage_id : graph.stages) {
    const std::string stage = ToString(stage_id);
    for (const std::string& id : awaited_earlier[stage]) all.push_back(id);
    const std::vector<const StageJob*> submit = ToSubmit(graph.Of(stage_id), work, earlier);
    if (submit.empty()) continue;
    const TaskLimits limits = LimitsOf(file.study, stage_id, submit, config);
    const fs::path logs = fs::path(store.root()) / stage / ("." + Name());
    fs::create_directories(logs);
    std::vector<std::string> hashes;
    for (const StageJob* job : submit) hashes.push_back(job->hash);
    const fs::path script_path = files / (stage + "-" + std::to_string(number) + ".sh");
    WriteTaskScript(script_path, file.study.name + "/" + stage + ", submission " + std::to_string(number), study_folder,
                    stage, hashes, logs);
    ScheduledJob job = StageArray(file.study.name + "/" + stage, script_path, static_cast<int>(submit.size()), limits,
                                  logs, submission.out);
    for (Stage input : SpecOf(stage_id).inputs) {
      for (const std::string& id : awaited[ToString(input)]) job.after_ok.push_back(id);
      for (const std::string& id : awaited_earlier[ToString(input)]) job.after_any.push_back(id);
    }
    const std::string id = scheduler_->Submit(job, config, submission.extra);
    awaited[stage].insert(id);
    all.push_back(id);
    submitted_tasks += job.tasks;
    record["stages"].push_back({{"stage", stage},
                                {"job", id},
                                {"hashes", hashes},
                                {"script", script_path.string()},
                                {"cpus", config.threads_per_job},
                                {"time_minutes", limits.minutes},
                                {"mem_mb", limits.memory_mb}});
    save();
    std::printf("%-9s job %s: %d tasks x %d core(s), time limit %d min, memory %lld MB%s%s\n", stage.c_str(),
                id.c_str(), job.tasks, config.threads_per_job, limits.minutes, limits.memory_mb, WaitsText(job).c_str(),
                AttemptsNote(limits).c_str());
  }
  if (record["stages"].empty() && all.empty()) {
    std::printf("nothing to submit: every job of %s is in the store\n", file.study.name.c_str());
    return FinishSubmittedStudy(study_folder.string());
  }
  if (record["stages"].empty()) {
    std::printf("nothing new to submit: the jobs missing are queued or running from an earlier submission\n");
  }
  if (!record["stages"].empty()) {
    const std::string report = SubmitReportJob(file.study.name, study_folder, number, all, submission);
    record["report_job"] = report;
    all.push_back(report);
    save();
    std::printf("report    job %s, after every task\n", report.c_str());
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("submitted %d tasks in %zu arrays in %.2f s; `grain status %s` shows where they stand\n", submitted_tasks,
              record["stages"].size(), seconds, study_folder.string().c_str());
  std::fflush(stdout);
  return submission.wait ? AwaitAll(graph, store, study_folder, submitted_at) : 0;
}

void BatchExecutor::SaveSubmissions(const fs::path& study_folder, nlohmann::json submissions,
                                    const nlohmann::json& latest) const {
  submissions.push_back(latest);
  WriteFileAtomically(SubmissionsPath(study_folder.string(), Name()),
                      nlohmann::json{{"submissions", submissions}}.dump(1) + "\n");
}

ScheduledJob BatchExecutor::StageArray(const std::string& name, const fs::path& script, int tasks,
                                       const TaskLimits& limits, const fs::path& logs, const std::string& out) const {
  ScheduledJob job;
  job.name = name;
  job.script = script.string();
  job.tasks = tasks;
  job.max_parallel = config_.max_parallel;
  job.cpus = config_.threads_per_job;
  job.minutes = limits.minutes;
  job.memory_mb = limits.memory_mb;
  job.log_folder = logs.string();
  job.workdir = fs::absolute(out).string();
  job.requeue = config_.requeue;
  return job;
}

void BatchExecutor::WriteTaskScript(const fs::path& path, const std::string& title, const fs::path& study_folder,
                                    const std::string& stage, const std::vector<std::string>& hashes,
                                    const fs::path& logs) const {
  // The hashes of the array, and the worker for its task's one.
  std::string script = "#!/bin/bash\n# " + title + " (written by grain run --executor " + Name() + ")\nhashes=(";
  for (const std::string& hash : hashes) script += " " + hash;
  script += " )\nexec " + ShellQuote(SelfExecutable()) + " --threads " + std::to_string(config_.threads_per_job) +
            " job " + ShellQuote(fs::absolute(study_folder).string()) + " " + stage + " \"${hashes[" +
            scheduler_->TaskIndex() + "]}\" --attach-log " + scheduler_->TaskLog(logs.string()) + " --attach-as " +
            scheduler_->AttachedLogName() + " --note \"" + scheduler_->TaskNote() + "\"\n";
  WriteFileAtomically(path.string(), script);
  fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add);
}

std::string BatchExecutor::SubmitReportJob(const std::string& study, const fs::path& study_folder, int number,
                                           const std::vector<std::string>& after, const Submission& submission) const {
  // The last job: the record and the report, once every task has ended however it ended.
  const fs::path files = study_folder / Name();
  const fs::path report_script = files / ("report-" + std::to_string(number) + ".sh");
  WriteFileAtomically(report_script.string(), "#!/bin/bash\nexec " + ShellQuote(SelfExecutable()) +
                                                  " --threads 1 job " +
                                                  ShellQuote(fs::absolute(study_folder).string()) + " report\n");
  ScheduledJob job;
  job.name = study + "/report";
  job.script = report_script.string();
  job.minutes = config_.min_minutes;
  job.log_folder = files.string();
  job.log_stem = "report";
  job.workdir = fs::absolute(submission.out).string();
  job.after_any = after;
  return scheduler_->Submit(job, config_, submission.extra);
}

int BatchExecutor::AwaitAll(const StageGraph& graph, const Store& store, const fs::path& study_folder,
                            fs::file_time_type submitted_at) const {
  // Every job this study has in the queue, this submission's and earlier ones'.
  const std::vector<std::string> ids = JobIds(study_folder.string());
  while (!LiveJobIds(ids).empty()) {
    std::this_thread::sleep_for(std::chrono::duration<double>(config_.poll_seconds));
  }
  int missing = 0;
  for (Stage stage : graph.stages) {
    for (const StageJob& job : graph.Of(stage)) missing += !JobComplete(store, job);
  }
  // The report of this submission: written by its report job after every task.
  const fs::path report = study_folder / "report.html";
  std::error_code error;
  const bool reported = fs::exists(report) && fs::last_write_time(report, error) >= submitted_at;
  std::printf(
      "done: %d jobs without a result; report %s\n", missing,
      reported ? report.string().c_str() : ("not written (see the report job's log in " + Name() + "/)").c_str());
  return missing == 0 && reported ? 0 : 1;
}

}  // namespace

std::unique_ptr<Executor> MakeBatchExecutor(std::unique_ptr<Scheduler> scheduler, const ExecutorConfig& config) {
  return std::make_unique<BatchExecutor>(std::move(scheduler), config);
}

bool HasSubmissions(const std::string& study_folder, const std::string& scheduler) {
  return fs::is_regular_file(SubmissionsPath(study_folder, scheduler));
}

}  // namespace grain
