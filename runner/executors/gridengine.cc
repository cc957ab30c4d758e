#include "runner/executors/gridengine.h"

#include <algorithm>

#include "common/error.h"

namespace grain {
namespace {

// qstat's states: r running, t being started, d being deleted (dr, dt), R restarted (Rr);
// the others wait: qw, hqw (held), Rq (to run again), Eqw (in error until cleared).
QueueState FromQstat(const std::string& state) {
  if (state.find('r') != std::string::npos || state.find('t') != std::string::npos) return QueueState::kRunning;
  return QueueState::kQueued;
}

// The text between <tag> and </tag> in `block` ("" when absent).
std::string Element(const std::string& block, const std::string& tag) {
  const std::string open = "<" + tag + ">", close = "</" + tag + ">";
  const size_t begin = block.find(open);
  if (begin == std::string::npos) return "";
  const size_t end = block.find(close, begin);
  return end == std::string::npos ? "" : block.substr(begin + open.size(), end - begin - open.size());
}

// qstat's task list: "3", "3-5:1", "1,4,7-9:2" (tasks counted from 1).
std::vector<long> TaskIds(const std::string& tasks) {
  std::vector<long> out;
  size_t at = 0;
  while (at < tasks.size()) {
    size_t comma = tasks.find(',', at);
    if (comma == std::string::npos) comma = tasks.size();
    const std::string range = tasks.substr(at, comma - at);
    at = comma + 1;
    try {
      const size_t dash = range.find('-');
      if (dash == std::string::npos) {
        out.push_back(std::stol(range));
        continue;
      }
      const size_t colon = range.find(':');
      const long first = std::stol(range.substr(0, dash));
      const long last = std::stol(range.substr(dash + 1, colon - dash - 1));
      const long step = colon == std::string::npos ? 1 : std::max(1L, std::stol(range.substr(colon + 1)));
      for (long t = first; t <= last && out.size() < (1u << 20); t += step) out.push_back(t);
    } catch (const std::exception&) {
      throw UserError("qstat: a task list grain cannot read: '" + tasks + "'");
    }
  }
  return out;
}

// A Grid Engine job name may not hold / : @ \ * ?
std::string JobName(std::string name) {
  for (char& c : name) {
    if (std::string("/:@\\*?\n\t\r").find(c) != std::string::npos) c = '.';
  }
  return name;
}

class GridEngineScheduler final : public Scheduler {
 public:
  std::string Name() const override { return "gridengine"; }

  void RequireCommands() const override {
    if (std::system("command -v qsub >/dev/null 2>&1 && command -v qstat >/dev/null 2>&1") != 0) {
      throw UserError(
          "--executor gridengine: qsub and qstat are not on PATH (run where Grid Engine's commands are, with "
          "SGE_ROOT and SGE_CELL set; scripts/sge-up.sh starts a single-node Grid Engine here)");
    }
  }

  // qsub -terse prints the job id, and for an array "<id>.<first>-<last>:<step>".
  std::string Submit(const ScheduledJob& job, const ExecutorConfig& config,
                     const std::vector<std::string>& extra) const override {
    std::vector<std::string> argv = {"qsub", "-terse", "-S", "/bin/bash", "-N", JobName(job.name)};
    if (!config.partition.empty()) argv.insert(argv.end(), {"-q", config.partition});
    if (!config.account.empty()) argv.insert(argv.end(), {"-P", config.account});
    if (job.tasks > 0) {
      argv.insert(argv.end(), {"-t", "1-" + std::to_string(job.tasks)});
      if (job.max_parallel > 0) argv.insert(argv.end(), {"-tc", std::to_string(job.max_parallel)});
      argv.insert(argv.end(), {"-o", job.log_folder + "/$JOB_ID.$TASK_ID.log"});
    } else {
      argv.insert(argv.end(), {"-o", job.log_folder + "/" + job.log_stem + "-$JOB_ID.log"});
    }
    argv.insert(argv.end(), {"-j", "y", "-wd", job.workdir, "-r", job.requeue && job.tasks > 0 ? "y" : "n"});
    if (job.cpus > 1) argv.insert(argv.end(), {"-pe", "smp", std::to_string(job.cpus)});
    // h_rt is enforced; memory is asked of the host's free memory (a site's consumable
    // memory complex differs from cluster to cluster: executor.sbatch_args adds it).
    argv.insert(argv.end(), {"-l", "h_rt=" + std::to_string(job.minutes * 60) +
                                       ",mem_free=" + std::to_string(job.memory_mb) + "M"});
    std::vector<std::string> after = job.after_ok;
    after.insert(after.end(), job.after_any.begin(), job.after_any.end());
    if (!after.empty()) {
      std::string held;
      for (const std::string& id : after) held += (held.empty() ? "" : ",") + id;
      argv.insert(argv.end(), {"-hold_jid", held});
    }
    return RunSubmit(argv, config, extra, job.script, '.');
  }

  std::map<std::string, QueueState> Queue() const override {
    const char* user = std::getenv("USER");
    const std::string output = RunQuery({"qstat", "-xml", "-u", user != nullptr && *user != '\0' ? user : "*"},
                                        "the Grid Engine executor needs its commands on PATH");
    // Read strictly: a queue misread as empty would have `grain status` advise submitting
    // again, and a second submission would run the running tasks twice.
    const auto unreadable = [&output](const std::string& why) {
      return UserError("qstat -xml printed what grain cannot read (" + why + "): \"" + Excerpt(Trimmed(output)) +
                       "\"; the queue cannot be read, and is not taken for empty");
    };
    if (output.find("<job_info") == std::string::npos || output.find("</job_info>") == std::string::npos) {
      throw unreadable("no <job_info> document");
    }
    std::map<std::string, QueueState> states;
    for (size_t at = output.find("<job_list"); at != std::string::npos; at = output.find("<job_list", at + 1)) {
      const size_t end = output.find("</job_list>", at);
      if (end == std::string::npos) throw unreadable("a <job_list> without its end");
      const std::string block = output.substr(at, end - at);
      const std::string job = Element(block, "JB_job_number"), tasks = Element(block, "tasks");
      const QueueState state = FromQstat(Element(block, "state"));
      if (job.empty() || !std::all_of(job.begin(), job.end(), [](char c) { return c >= '0' && c <= '9'; })) {
        throw unreadable("a job whose JB_job_number is not a number");
      }
      if (tasks.empty()) {
        states[job] = state;
        continue;
      }
      for (long task : TaskIds(tasks)) states[job + "_" + std::to_string(task - 1)] = state;
    }
    return states;
  }

  void Cancel(const std::vector<std::string>& ids) const override { RunCancel("qdel", ids); }

  std::string TaskIndex() const override { return "$((SGE_TASK_ID - 1))"; }
  std::string TaskLog(const std::string& log_folder) const override {
    return ShellQuote(log_folder) + "/\"${JOB_ID}.${SGE_TASK_ID}.log\"";
  }
  std::string TaskNote() const override {
    return "gridengine job ${JOB_ID} (task ${SGE_TASK_ID}) on $(hostname -s), restart ${RESTARTED:-0}";
  }
  std::vector<OwnOption> OwnOptions() const override {
    return {{"-t", ""},
            {"-tc", ""},
            {"-hold_jid", ""},
            {"-hold_jid_ad", ""},
            {"-N", ""},
            {"-o", ""},
            {"-e", ""},
            {"-j", ""},
            {"-wd", ""},
            {"-cwd", ""},
            {"-terse", ""},
            {"-S", ""},
            {"-q", "executor.partition (--partition)"},
            {"-P", "executor.account (--account)"},
            {"-pe", "executor.threads_per_job (--threads-per-job)"},
            {"-r", "executor.requeue (--no-requeue)"}};
  }
  std::string SubmitCommand() const override { return "qsub"; }
  std::string ExampleOption() const override { return "-l h_vmem=4G"; }
  int MaxOptionValues() const override { return 1; }  // -pe, the one of two values, is grain's
  bool AttachedShortOptions() const override { return false; }
  // grain's -l h_rt=...,mem_free=... (and their shortcuts in Grid Engine's complex).
  std::vector<std::string> OwnResources() const override { return {"h_rt", "mem_free", "mf"}; }

  std::string AttachedLogName() const override { return "gridengine.log"; }
  // "<job>_<task from 0>": Grid Engine's log counts tasks from 1.
  std::string TaskLogName(const std::string& id) const override {
    const size_t underscore = id.find('_');
    if (underscore == std::string::npos) return id + ".log";
    return id.substr(0, underscore) + "." + std::to_string(std::stol(id.substr(underscore + 1)) + 1) + ".log";
  }
};

}  // namespace

std::unique_ptr<Scheduler> MakeGridEngineScheduler() { return std::make_unique<GridEngineScheduler>(); }

}  // namespace grain
