#pragma once
// A batch scheduler as the batch executor (runner/executors/batch.h) sees it: what Slurm,
// Grid Engine, PBS or LSF differ in: how an array of tasks (or one job) is submitted with
// its limits and dependencies, how the queue is read, how jobs are cancelled, and the shell
// words a task script reads its index and log from. Everything else (which jobs, scripts,
// dependencies from the stage graph, limits, submissions.json, requeue, the report job) is
// the batch executor's. CONTRIBUTING.md, "Adding a batch scheduler".
#include <map>
#include <string>
#include <vector>

#include "runner/executors/executor.h"
#include "runner/pipeline/executor_config.h"

namespace grain {

// One submission to the scheduler: an array of `tasks` tasks, or (tasks 0) a single job.
struct ScheduledJob {
  std::string name;                    // "<study>/<stage>"
  std::string script;                  // the script each task runs (executable)
  int tasks = 0;                       // array tasks, indexed 0..tasks-1 in the script (TaskIndex)
  int max_parallel = 0;                // of them running at once (0: no limit)
  int cpus = 1;                        // cores per task
  int minutes = 10;                    // time limit per task
  long long memory_mb = 1024;          // memory per task
  std::string log_folder;              // the tasks' own logs (TaskLogName of their ids)
  std::string log_stem;                // a single job's log: <log_folder>/<log_stem>-<job id>.log
  std::string workdir;                 // where the tasks start
  bool requeue = true;                 // run a task again after a node failure or preemption
  std::vector<std::string> after_ok;   // start once these jobs all ended well
  std::vector<std::string> after_any;  // start once these jobs all ended, however
};

class Scheduler {
 public:
  virtual ~Scheduler() = default;
  // "slurm": the executor's name, and the folders of its files (studies/<name>/<Name()>/,
  // <store>/<stage>/.<Name()>/).
  virtual std::string Name() const = 0;
  // Throws UserError naming what is missing when the scheduler's commands cannot be run here.
  virtual void RequireCommands() const = 0;
  // Submits `job` with the executor's settings (partition, account, extra options from the
  // study and `extra` from the command line); returns its job id. UserError when refused.
  virtual std::string Submit(const ScheduledJob& job, const ExecutorConfig& config,
                             const std::vector<std::string>& extra) const = 0;
  // This user's jobs in the queue now: "<job>_<task>" (task 0-based, as TaskIndex) for array
  // tasks, "<job>" for single jobs. UserError when the queue cannot be read.
  virtual std::map<std::string, QueueState> Queue() const = 0;
  // Cancels these jobs (whole arrays); UserError when that failed and some are still queued.
  virtual void Cancel(const std::vector<std::string>& ids) const = 0;
  // In a task script: the task's 0-based index, the path of its own log, a note for its
  // job.log's start line (shell words, expanded when the task runs), and the name the log is
  // linked under in the job's folder.
  virtual std::string TaskIndex() const = 0;
  virtual std::string TaskLog(const std::string& log_folder) const = 0;
  virtual std::string TaskNote() const = 0;
  virtual std::string AttachedLogName() const = 0;
  // The file name of task `id`'s log ("<job>_<task>") in the log folder.
  virtual std::string TaskLogName(const std::string& id) const = 0;

  // The options grain's submissions set themselves, which extra options may not repeat (the
  // scheduler would take the later one, and an --array or --dependency of the user's would
  // undo the stage graph), each with the key that sets it instead ("": none, grain's own).
  struct OwnOption {
    std::string name;     // "--array", "-a", "-hold_jid"
    std::string instead;  // "executor.threads_per_job (--threads-per-job)"
  };
  virtual std::vector<OwnOption> OwnOptions() const = 0;
  virtual std::string SubmitCommand() const = 0;  // "sbatch"
  virtual std::string ExampleOption() const = 0;  // "--qos=long"
  // How many words may follow an option word without "=" as its values ("-l h_vmem=4G": 1),
  // and whether a short option takes its value attached ("-a0-3").
  virtual int MaxOptionValues() const = 0;
  virtual bool AttachedShortOptions() const = 0;
  // Whether the submit command takes an unambiguous prefix of a long option for the option
  // (sbatch: "--arr" is "--array"), so a prefix of grain's own is grain's own.
  virtual bool ExpandsLongOptionPrefixes() const { return false; }
  // The resources grain requests itself in "-l name=value,...", and their short names
  // (Grid Engine: h_rt, mem_free): another -l may not name them.
  virtual std::vector<std::string> OwnResources() const { return {}; }
  // Throws UserError naming `source` ("--sbatch-arg", "executor.sbatch_args") and the word
  // when `words` hold a word that is not an option or a value of one (the submit command
  // would take it for the script) or an option grain sets itself.
  void RequireExtraOptions(const std::vector<std::string>& words, const std::string& source) const;

  // How long one scheduler command may take before it is stopped (executor.command_timeout).
  void SetCommandTimeout(double seconds) { command_timeout_ = seconds; }

 protected:
  static constexpr int kAttempts = 4;  // of a query or a cancel, a few seconds apart
  // What the adaptors share around their commands. Runs the submit command `argv` with the
  // study's and the command line's extra options and the script appended; the job id is
  // the last output line up to `id_end` (messages a site prints come first), digits only.
  // Asked once: a submission that timed out may have been made.
  std::string RunSubmit(std::vector<std::string> argv, const ExecutorConfig& config,
                        const std::vector<std::string>& extra, const std::string& script, char id_end) const;
  // The queue command's output, asked up to kAttempts times (a busy controller times out now
  // and then); UserError naming `what_runs_it` when it cannot be run at all.
  std::string RunQuery(const std::vector<std::string>& argv, const std::string& what_runs_it) const;
  // Runs the cancel command on `ids` (again when it timed out, up to kAttempts times); a
  // complaint counts only when some of them are still in the queue (a job that ended in
  // between makes every scheduler complain).
  void RunCancel(const std::string& command, const std::vector<std::string>& ids) const;

  double command_timeout_ = 120;
};

// Shared by the adaptors (and the batch executor): a word quoted for sh; a command run (every
// word quoted) with its exit code, standard output and standard error, stopped (its process
// group) after `timeout_seconds` with the code kTimedOut; a failed command's message (the
// command, its exit or how long it was waited for, its errors); text without trailing
// blanks; words.
constexpr int kTimedOut = -2;
std::string ShellQuote(const std::string& word);
int RunCommand(const std::vector<std::string>& argv, std::string* output, std::string* errors, double timeout_seconds);
std::string CommandFailure(const std::string& command, int code, const std::string& errors, double timeout_seconds);
std::string Trimmed(std::string text);
// A command's output for a message: whole up to 600 bytes, else its start and end around
// how much was left out (a scheduler that prints megabytes does not fill the terminal).
std::string Excerpt(const std::string& text);
std::vector<std::string> Words(const std::string& text);

}  // namespace grain
