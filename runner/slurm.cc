#include "runner/slurm.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "runner/estimates.h"
#include "runner/provenance.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

std::string Quote(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Runs a command (no shell between: every word quoted) and returns its exit code, with its
// standard output in *output and its standard error in *errors.
int Shell(const std::vector<std::string>& argv, std::string* output, std::string* errors) {
  char errors_path[] = "/tmp/grain-slurm-XXXXXX";
  const int fd = mkstemp(errors_path);
  if (fd >= 0) close(fd);
  std::string command;
  for (const std::string& word : argv) command += Quote(word) + " ";
  command += fd >= 0 ? "2>" + Quote(errors_path) : "2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[4096];
  output->clear();
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output->append(buffer, n);
  const int status = pclose(pipe);
  *errors = fd >= 0 ? ReadWholeFile(errors_path) : "";
  if (fd >= 0) unlink(errors_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Trimmed(std::string text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  return text;
}

std::string SubmissionsPath(const std::string& study_folder) {
  return (fs::path(study_folder) / "slurm" / "submissions.json").string();
}

nlohmann::json ReadSubmissions(const std::string& study_folder) {
  const std::string path = SubmissionsPath(study_folder);
  if (!fs::is_regular_file(path)) return nlohmann::json::array();
  try {
    return nlohmann::json::parse(ReadWholeFile(path)).at("submissions");
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not grain's record of Slurm submissions: " + e.what());
  }
}

// squeue's view of this user's jobs: "<array>_<task>" (or "<job>") -> compact state.
// Asked a few times before giving up: a busy controller times out now and then.
std::map<std::string, std::string> QueueStates() {
  std::string output, errors;
  int code = 0;
  for (int attempt = 0; attempt < 4; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::seconds(2 * attempt));
    // -a: jobs in hidden partitions too.
    code = Shell({"squeue", "--me", "-a", "-h", "-r", "-o", "%i %t"}, &output, &errors);
    if (code == 0) break;
  }
  if (code != 0) {
    throw UserError("squeue failed (exit " + std::to_string(code) + "): " + Trimmed(errors + output) +
                    (code == 127 ? " (the Slurm executor needs Slurm's commands on PATH)" : ""));
  }
  std::map<std::string, std::string> states;
  std::istringstream lines(output);
  for (std::string id, state; lines >> id >> state;) states[id] = state;
  return states;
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
    limits.attempts = static_cast<int>(std::min<double>(std::ceil(wanted / config.max_minutes), 1 << 30));
    limits.minutes = config.max_minutes;
  }
  limits.memory_mb = std::max<long long>(
      512, static_cast<long long>(std::ceil(JobMemoryBytes(study, stage) * config.memory_factor / (1 << 20))));
  return limits;
}

// The jobs of a stage a submission sends: not complete, and not queued or running from an
// earlier submission.
std::vector<const StageJob*> ToSubmit(const std::vector<StageJob>& jobs, const Store& store,
                                      const std::map<std::string, SlurmTask>& earlier) {
  std::vector<const StageJob*> out;
  for (const StageJob& job : jobs) {
    if (JobComplete(store, job)) continue;
    const auto it = earlier.find(ToString(job.stage) + "/" + job.hash);
    if (it != earlier.end() && !it->second.state.empty()) continue;
    out.push_back(&job);
  }
  return out;
}

std::string Now() {
  const std::time_t now = std::time(nullptr);
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return text;
}

std::string SelfExecutable() {
  std::error_code error;
  const fs::path self = fs::read_symlink("/proc/self/exe", error);
  if (error) throw UserError("cannot find the grain executable for the Slurm tasks: " + error.message());
  return self.string();
}

std::vector<std::string> Words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> words;
  for (std::string word; in >> word;) words.push_back(word);
  return words;
}

// sbatch with the options every grain job gets; returns the job id (--parsable: the first
// field of the last line of its output; messages a site prints go to stderr or come first).
std::string Sbatch(std::vector<std::string> options, const ExecutorConfig& config,
                   const std::vector<std::string>& extra, const std::string& script) {
  std::vector<std::string> argv = {"sbatch", "--parsable"};
  if (!config.partition.empty()) argv.push_back("--partition=" + config.partition);
  if (!config.account.empty()) argv.push_back("--account=" + config.account);
  argv.insert(argv.end(), options.begin(), options.end());
  for (const std::string& word : Words(config.sbatch_args)) argv.push_back(word);
  argv.insert(argv.end(), extra.begin(), extra.end());
  argv.push_back(script);
  std::string output, errors;
  const int code = Shell(argv, &output, &errors);
  output = Trimmed(output);
  const std::string last = output.substr(output.find_last_of('\n') == std::string::npos ? 0 : output.rfind('\n') + 1);
  const std::string id = last.substr(0, last.find(';'));
  if (code != 0 || id.empty() || !std::all_of(id.begin(), id.end(), ::isdigit)) {
    throw UserError("sbatch " + script + " failed (exit " + std::to_string(code) + "): " + Trimmed(errors + output));
  }
  return id;
}

}  // namespace

std::map<std::string, SlurmTask> SubmittedTasks(const std::string& study_folder) {
  const nlohmann::json submissions = ReadSubmissions(study_folder);
  std::map<std::string, SlurmTask> tasks;
  if (submissions.empty()) return tasks;
  for (const nlohmann::json& submission : submissions) {
    for (const nlohmann::json& stage : submission.at("stages")) {
      const std::string name = stage.at("stage"), job = stage.at("job");
      const std::vector<std::string> hashes = stage.at("hashes");
      for (size_t i = 0; i < hashes.size(); ++i) {
        tasks[name + "/" + hashes[i]] = {name, hashes[i], job + "_" + std::to_string(i), ""};
      }
    }
  }
  const std::map<std::string, std::string> states = QueueStates();
  for (auto& [key, task] : tasks) {
    const auto it = states.find(task.id);
    if (it != states.end()) task.state = it->second;
  }
  return tasks;
}

std::vector<std::string> SubmittedJobIds(const std::string& study_folder) {
  std::vector<std::string> ids;
  for (const nlohmann::json& submission : ReadSubmissions(study_folder)) {
    for (const nlohmann::json& stage : submission.at("stages")) ids.push_back(stage.at("job"));
    if (submission.contains("report_job")) ids.push_back(submission.at("report_job"));
  }
  return ids;
}

std::vector<std::string> LiveJobIds(const std::vector<std::string>& ids) {
  if (ids.empty()) return {};
  const std::map<std::string, std::string> states = QueueStates();
  std::set<std::string> live;
  for (const auto& [id, state] : states) {
    const std::string job = id.substr(0, id.find('_'));
    if (std::find(ids.begin(), ids.end(), job) != ids.end()) live.insert(job);
  }
  return {live.begin(), live.end()};
}

void PrintClusterCost(const StudyFile& file, const StageGraph& graph, const Store& store,
                      const ExecutorConfig& config) {
  std::printf(
      "  on Slurm (%d core(s) per task, time limit %.3g x the estimate and at least %d min, at most %s tasks of "
      "a stage at once):\n",
      config.threads_per_job, config.time_factor, config.min_minutes,
      config.max_parallel > 0 ? std::to_string(config.max_parallel).c_str() : "all");
  std::map<std::string, double> finish_estimate, finish_limit;  // the longest chain ending at each stage
  int tasks = 0;
  double requested = 0, estimated = 0;
  for (Stage id : graph.stages) {
    const std::string stage = ToString(id);
    const std::vector<const StageJob*> submit = ToSubmit(graph.Of(id), store, {});
    double start_estimate = 0, start_limit = 0;
    for (Stage input : SpecOf(id).inputs) {
      start_estimate = std::max(start_estimate, finish_estimate[ToString(input)]);
      start_limit = std::max(start_limit, finish_limit[ToString(input)]);
    }
    finish_estimate[stage] = start_estimate;
    finish_limit[stage] = start_limit;
    if (submit.empty()) {
      std::printf("    %-9s nothing to submit\n", stage.c_str());
      continue;
    }
    const TaskLimits limits = LimitsOf(file.study, id, submit, config);
    const int n = static_cast<int>(submit.size());
    const double waves = config.max_parallel > 0 ? std::ceil(static_cast<double>(n) / config.max_parallel) : 1;
    finish_estimate[stage] += waves * limits.estimate_seconds / 3600;
    finish_limit[stage] += waves * limits.attempts * limits.minutes / 60.0;
    double work = 0;
    for (const StageJob* job : submit) work += job->estimate_seconds;
    tasks += n;
    requested += n * config.threads_per_job * limits.attempts * limits.minutes / 60.0;
    estimated += work / 3600;
    std::printf("    %-9s %3d tasks x %d core(s), --time %d min, --mem %lld MB%s\n", stage.c_str(), n,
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

int SubmitStudy(const StudyFile& file, const StageGraph& graph, const Store& store, const ExecutorConfig& config,
                const SubmitRequest& request) {
  const auto start = std::chrono::steady_clock::now();
  const fs::file_time_type submitted_at = fs::file_time_type::clock::now();
  const fs::path study_folder = fs::path(request.out) / "studies" / file.study.name;
  const fs::path slurm_folder = study_folder / "slurm";
  fs::create_directories(slurm_folder);
  const std::map<std::string, SlurmTask> earlier = SubmittedTasks(study_folder.string());
  const nlohmann::json submissions = ReadSubmissions(study_folder.string());
  const int number = static_cast<int>(submissions.size()) + 1;
  const std::string grain = SelfExecutable();
  // Per stage, the arrays its dependents wait for: this submission's (afterok: a task that
  // errored stops the stages that read it) and earlier ones still queued or running
  // (afterany: such an array may hold a task that already ended without its result, and
  // what its dependents lack makes them errors, not results).
  std::map<std::string, std::set<std::string>> awaited, awaited_earlier;
  for (const auto& [key, task] : earlier) {
    if (!task.state.empty()) awaited_earlier[task.stage].insert(task.id.substr(0, task.id.find('_')));
  }
  nlohmann::json record = {{"time", Now()}, {"stages", nlohmann::json::array()}};
  // Recorded after every sbatch, so that a submission failing half-way leaves what it sent
  // known to `grain status`, `grain cancel` and the next submission.
  const auto save = [&] {
    nlohmann::json updated = submissions;
    updated.push_back(record);
    WriteFileAtomically(SubmissionsPath(study_folder.string()),
                        nlohmann::json{{"submissions", updated}}.dump(1) + "\n");
  };
  int submitted_tasks = 0;
  std::vector<std::string> all;
  for (Stage stage_id : graph.stages) {
    const std::string stage = ToString(stage_id);
    for (const std::string& id : awaited_earlier[stage]) all.push_back(id);
    const std::vector<const StageJob*> submit = ToSubmit(graph.Of(stage_id), store, earlier);
    if (submit.empty()) continue;
    const TaskLimits limits = LimitsOf(file.study, stage_id, submit, config);
    const fs::path logs = fs::path(store.root()) / stage / ".slurm";
    fs::create_directories(logs);
    // The task script: the hashes of the array, and the worker for its task's one.
    std::string script = "#!/bin/bash\n# " + file.study.name + "/" + stage + ", submission " + std::to_string(number) +
                         " (written by grain run --executor slurm)\nhashes=(";
    std::vector<std::string> hashes;
    for (const StageJob* job : submit) {
      script += " " + job->hash;
      hashes.push_back(job->hash);
    }
    script += " )\nexec " + Quote(grain) + " --threads " + std::to_string(config.threads_per_job) + " job " +
              Quote(fs::absolute(study_folder).string()) + " " + stage +
              " \"${hashes[$SLURM_ARRAY_TASK_ID]}\" --attach-log " + Quote(logs.string()) +
              "/\"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}.log\" --note \"slurm job ${SLURM_JOB_ID} (array "
              "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}) on $(hostname -s), restart ${SLURM_RESTART_COUNT:-0}\"\n";
    const fs::path script_path = slurm_folder / (stage + "-" + std::to_string(number) + ".sh");
    WriteFileAtomically(script_path.string(), script);
    fs::permissions(script_path, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add);
    std::vector<std::string> options = {"--job-name=" + file.study.name + "/" + stage,
                                        "--array=0-" + std::to_string(submit.size() - 1) +
                                            (config.max_parallel > 0 ? "%" + std::to_string(config.max_parallel) : ""),
                                        "--cpus-per-task=" + std::to_string(config.threads_per_job),
                                        "--time=" + std::to_string(limits.minutes),
                                        "--mem=" + std::to_string(limits.memory_mb) + "M",
                                        "--output=" + (logs / "%A_%a.log").string(),
                                        "--open-mode=append",
                                        "--chdir=" + fs::absolute(request.out).string(),
                                        config.requeue ? "--requeue" : "--no-requeue"};
    std::string after_ok, after_any;
    for (Stage input : SpecOf(stage_id).inputs) {
      for (const std::string& id : awaited[ToString(input)]) after_ok += ":" + id;
      for (const std::string& id : awaited_earlier[ToString(input)]) after_any += ":" + id;
    }
    const std::string dependency = (after_ok.empty() ? "" : "afterok" + after_ok) +
                                   (after_ok.empty() || after_any.empty() ? "" : ",") +
                                   (after_any.empty() ? "" : "afterany" + after_any);
    if (!dependency.empty()) {
      options.push_back("--dependency=" + dependency);
      options.push_back("--kill-on-invalid-dep=yes");  // a stage whose inputs errored does not wait forever
    }
    const std::string id = Sbatch(options, config, request.sbatch_args, script_path.string());
    awaited[stage].insert(id);
    all.push_back(id);
    submitted_tasks += static_cast<int>(submit.size());
    record["stages"].push_back({{"stage", stage},
                                {"job", id},
                                {"hashes", hashes},
                                {"script", script_path.string()},
                                {"cpus", config.threads_per_job},
                                {"time_minutes", limits.minutes},
                                {"mem_mb", limits.memory_mb}});
    save();
    std::printf("%-9s job %s: %zu tasks x %d core(s), --time %d min, --mem %lld MB%s%s\n", stage.c_str(), id.c_str(),
                submit.size(), config.threads_per_job, limits.minutes, limits.memory_mb,
                dependency.empty() ? "" : (", " + dependency).c_str(), AttemptsNote(limits).c_str());
  }
  if (record["stages"].empty() && all.empty()) {
    std::printf("nothing to submit: every job of %s is in the store\n", file.study.name.c_str());
    return FinishSubmittedStudy(study_folder.string());
  }
  if (record["stages"].empty()) {
    std::printf("nothing new to submit: the jobs missing are queued or running from an earlier submission\n");
  }
  if (!record["stages"].empty()) {
    // The last job: the record and the report, once every task has ended however it ended.
    const fs::path report_script = slurm_folder / ("report-" + std::to_string(number) + ".sh");
    WriteFileAtomically(report_script.string(), "#!/bin/bash\nexec " + Quote(grain) + " --threads 1 job " +
                                                    Quote(fs::absolute(study_folder).string()) + " report\n");
    std::string after;
    for (const std::string& id : all) after += ":" + id;
    const std::string report =
        Sbatch({"--job-name=" + file.study.name + "/report", "--cpus-per-task=1",
                "--time=" + std::to_string(config.min_minutes), "--mem=1024M",
                "--output=" + (slurm_folder / "report-%j.log").string(),
                "--chdir=" + fs::absolute(request.out).string(), "--dependency=afterany" + after},
               config, request.sbatch_args, report_script.string());
    record["report_job"] = report;
    all.push_back(report);
    save();
    std::printf("report    job %s, after every task\n", report.c_str());
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("submitted %d tasks in %zu arrays in %.2f s; `grain status %s` shows where they stand\n", submitted_tasks,
              record["stages"].size(), seconds, study_folder.string().c_str());
  std::fflush(stdout);
  if (!request.wait) return 0;
  // Every job this study has in the queue, this submission's and earlier ones'.
  const std::vector<std::string> ids = SubmittedJobIds(study_folder.string());
  while (!LiveJobIds(ids).empty()) {
    std::this_thread::sleep_for(std::chrono::duration<double>(config.poll_seconds));
  }
  int missing = 0;
  for (Stage stage : graph.stages) {
    for (const StageJob& job : graph.Of(stage)) missing += !JobComplete(store, job);
  }
  // The report of this submission: written by its report job after every task.
  const fs::path report = study_folder / "report.html";
  std::error_code error;
  const bool reported = fs::exists(report) && fs::last_write_time(report, error) >= submitted_at;
  std::printf("done: %d jobs without a result; report %s\n", missing,
              reported ? report.string().c_str() : "not written (see the report job's log in slurm/)");
  return missing == 0 && reported ? 0 : 1;
}

int FinishSubmittedStudy(const std::string& study_folder) {
  const SubmittedStudy submitted(study_folder);
  const StudyFile& file = submitted.file;
  const SubmittedInvocation& invocation = submitted.invocation;
  const Store& store = submitted.store;
  const StageGraph& graph = submitted.graph;
  const std::string& out = submitted.out;
  StudyRecord record;
  record.study = file.study.name;
  record.config = invocation.config;
  record.provenance = CurrentProvenance(invocation.threads_per_job, file.study.dataset.seed);
  record.stages = StoredStageRecords(graph, store);
  int errors = 0;
  for (const StageRecord& stage : record.stages) errors += stage.errors;
  const int code = FinishStudy(file, graph, store, out, invocation.sets, record);
  return errors > 0 ? 1 : code;
}

}  // namespace grain
