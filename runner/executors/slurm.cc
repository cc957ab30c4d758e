#include "runner/executors/slurm.h"

#include <algorithm>
#include <set>
#include <sstream>

#include "common/error.h"

namespace grain {
namespace {

// squeue's compact states: PD pending, R running, CG completing, CF configuring; the others
// (S suspended, RQ requeued, RS, RH, ...) wait.
QueueState FromSqueue(const std::string& state) {
  if (state == "R" || state == "CG" || state == "CF") return QueueState::kRunning;
  return QueueState::kQueued;
}

// "123" or an array task's "123_4".
bool IsJobId(const std::string& id) {
  const size_t underscore = id.find('_');
  const auto digits = [](const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (underscore == std::string::npos) return digits(id);
  return digits(id.substr(0, underscore)) && digits(id.substr(underscore + 1));
}

// squeue's compact job state codes (squeue(1), JOB STATE CODES).
bool IsSqueueState(const std::string& state) {
  static const std::set<std::string> codes = {"BF", "CA", "CD", "CF", "CG", "DL", "F",  "NF", "OOM", "PD", "PR", "R",
                                              "RD", "RF", "RH", "RQ", "RS", "RV", "SI", "SE", "SO",  "ST", "S",  "TO"};
  return codes.count(state) > 0;
}

std::string Joined(const std::vector<std::string>& ids) {
  std::string out;
  for (const std::string& id : ids) out += ":" + id;
  return out;
}

class SlurmScheduler final : public Scheduler {
 public:
  std::string Name() const override { return "slurm"; }

  void RequireCommands() const override {
    if (std::system("command -v sbatch >/dev/null 2>&1 && command -v squeue >/dev/null 2>&1") != 0) {
      throw UserError(
          "--executor slurm: sbatch and squeue are not on PATH (run where Slurm's commands are, e.g. a "
          "login node; scripts/slurm-up.sh starts a single-node Slurm here)");
    }
  }

  // sbatch with the options every grain job gets; the job id is the first field of the last
  // line of --parsable's output (messages a site prints go to stderr or come first).
  std::string Submit(const ScheduledJob& job, const ExecutorConfig& config,
                     const std::vector<std::string>& extra) const override {
    std::vector<std::string> argv = {"sbatch", "--parsable"};
    if (!config.partition.empty()) argv.push_back("--partition=" + config.partition);
    if (!config.account.empty()) argv.push_back("--account=" + config.account);
    argv.push_back("--job-name=" + job.name);
    if (job.tasks > 0) {
      argv.push_back("--array=0-" + std::to_string(job.tasks - 1) +
                     (job.max_parallel > 0 ? "%" + std::to_string(job.max_parallel) : ""));
    }
    argv.push_back("--cpus-per-task=" + std::to_string(job.cpus));
    argv.push_back("--time=" + std::to_string(job.minutes));
    argv.push_back("--mem=" + std::to_string(job.memory_mb) + "M");
    if (job.tasks > 0) {
      argv.push_back("--output=" + job.log_folder + "/%A_%a.log");
      argv.push_back("--open-mode=append");
    } else {
      argv.push_back("--output=" + job.log_folder + "/" + job.log_stem + "-%j.log");
    }
    argv.push_back("--chdir=" + job.workdir);
    if (job.tasks > 0) argv.push_back(job.requeue ? "--requeue" : "--no-requeue");
    const std::string dependency = (job.after_ok.empty() ? "" : "afterok" + Joined(job.after_ok)) +
                                   (job.after_ok.empty() || job.after_any.empty() ? "" : ",") +
                                   (job.after_any.empty() ? "" : "afterany" + Joined(job.after_any));
    if (!dependency.empty()) {
      argv.push_back("--dependency=" + dependency);
      // A stage whose inputs errored does not wait forever.
      if (job.tasks > 0) argv.push_back("--kill-on-invalid-dep=yes");
    }
    return RunSubmit(argv, config, extra, job.script, ';');
  }

  // Asked a few times before giving up: a busy controller times out now and then.
  std::map<std::string, QueueState> Queue() const override {
    // -a: jobs in hidden partitions too; -r: one line per array task.
    const std::string output = RunQuery({"squeue", "--me", "-a", "-h", "-r", "-o", "%i %t"},
                                        "the Slurm executor needs Slurm's commands on PATH");
    // Read strictly: a queue misread as empty would have `grain status` advise submitting
    // again, and a second submission would run the running tasks twice.
    std::map<std::string, QueueState> states;
    std::istringstream lines(output);
    for (std::string line; std::getline(lines, line);) {
      std::istringstream words(line);
      std::string id, state, more;
      if (!(words >> id)) continue;  // a blank line
      const bool read = static_cast<bool>(words >> state) && !(words >> more) && IsJobId(id) && IsSqueueState(state);
      if (!read) {
        throw UserError("squeue printed a line that is not \"<job id> <state>\": \"" + Excerpt(line) +
                        "\"; the queue cannot be read, and is not taken for empty");
      }
      states[id] = FromSqueue(state);
    }
    return states;
  }

  void Cancel(const std::vector<std::string>& ids) const override { RunCancel("scancel", ids); }

  std::string TaskIndex() const override { return "$SLURM_ARRAY_TASK_ID"; }
  std::string TaskLog(const std::string& log_folder) const override {
    return ShellQuote(log_folder) + "/\"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}.log\"";
  }
  std::string TaskNote() const override {
    return "slurm job ${SLURM_JOB_ID} (array ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}) on $(hostname -s), "
           "restart ${SLURM_RESTART_COUNT:-0}";
  }
  std::vector<OwnOption> OwnOptions() const override {
    return {{"--array", ""},
            {"-a", ""},
            {"--dependency", ""},
            {"-d", ""},
            {"--kill-on-invalid-dep", ""},
            {"--job-name", ""},
            {"-J", ""},
            {"--output", ""},
            {"-o", ""},
            {"--error", ""},
            {"-e", ""},
            {"--open-mode", ""},
            {"--chdir", ""},
            {"-D", ""},
            {"--parsable", ""},
            {"--wrap", ""},
            {"--partition", "executor.partition (--partition)"},
            {"-p", "executor.partition (--partition)"},
            {"--account", "executor.account (--account)"},
            {"-A", "executor.account (--account)"},
            {"--cpus-per-task", "executor.threads_per_job (--threads-per-job)"},
            {"-c", "executor.threads_per_job (--threads-per-job)"},
            {"--time", "executor.time_factor, min_minutes and max_minutes (--time-factor, --max-minutes)"},
            {"-t", "executor.time_factor, min_minutes and max_minutes (--time-factor, --max-minutes)"},
            {"--mem", "executor.memory_factor"},
            {"--requeue", "executor.requeue"},
            {"--no-requeue", "executor.requeue (--no-requeue)"}};
  }
  std::string SubmitCommand() const override { return "sbatch"; }
  std::string ExampleOption() const override { return "--qos=long"; }
  int MaxOptionValues() const override { return 1; }
  bool AttachedShortOptions() const override { return true; }
  bool ExpandsLongOptionPrefixes() const override { return true; }

  std::string AttachedLogName() const override { return "slurm.log"; }
  std::string TaskLogName(const std::string& id) const override { return id + ".log"; }
};

}  // namespace

std::unique_ptr<Scheduler> MakeSlurmScheduler() { return std::make_unique<SlurmScheduler>(); }

}  // namespace grain
