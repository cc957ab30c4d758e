#pragma once
// How a study's jobs are run (docs/architecture.md, "Executors"): one interface, a local
// implementation (this machine, runner/executors/local.h) and a batch implementation over a
// scheduler adaptor (runner/executors/batch.h: what Slurm and its peers share; Slurm is
// runner/executors/slurm.h). `grain run` submits through it, `grain status` and `grain
// cancel` ask it about a study folder.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "formats/store.h"
#include "runner/pipeline/executor_config.h"
#include "runner/pipeline/stage_graph.h"

namespace grain {

// What `grain run` hands an executor.
struct Submission {
  const StudyFile* file = nullptr;
  const StageGraph* graph = nullptr;  // against `store`
  const Store* store = nullptr;
  std::string out;                 // absolute
  std::string config;              // the study file as the user named it
  std::vector<std::string> sets;   // its --set overrides
  std::vector<std::string> force;  // local: stages to redo, with the stages after them
  int jobs = 1;                    // local: jobs at once
  int threads = 1;                 // local: threads in all
  bool wait = false;               // batch: return when every task has left the queue
  std::vector<std::string> extra;  // batch: more scheduler options, one word each
};

// Where a submitted job stands in an executor's queue.
enum class QueueState {
  kQueued,   // waiting (for its inputs, or for room)
  kRunning,  // running, or ending
  kGone,     // no longer in the queue: ended, with or without its result
};

struct QueuedTask {
  std::string stage, hash;
  std::string id;  // the executor's name for it, e.g. Slurm's "<array>_<task>"
  QueueState state = QueueState::kGone;
  std::string log;  // where its own log is, when it has one
};

class Executor {
 public:
  virtual ~Executor() = default;
  // "local", or the scheduler's name (also the study folder's subfolder of its files).
  virtual std::string Name() const = 0;
  // Throws UserError when this executor cannot run here (a scheduler's commands missing).
  virtual void RequireUsable() const {}
  // Throws UserError naming the word when the command line's extra submit options
  // (--sbatch-arg) cannot be given (the batch executors: RequireExtraOptions).
  virtual void RequireOptions(const std::vector<std::string>& /*extra*/) const {}
  // Runs or submits the jobs the store lacks, and writes the record and the report once they
  // are done (or has that done). Returns the exit code (`grain run`'s).
  virtual int Submit(const Submission& submission) = 0;
  // Per "<stage>/<hash>", the jobs of `study_folder` (whose graph against its store is
  // `graph`) this executor has queued, running or seen leave its queue (the local executor:
  // those running now). Throws UserError when the scheduler cannot be asked.
  virtual std::map<std::string, QueuedTask> Status(const std::string& study_folder, const StageGraph& graph,
                                                   const Store& store) const = 0;
  // Cancels the study's queued and running jobs; prints what it did. Returns the exit code.
  virtual int Cancel(const std::string& study_folder) const = 0;
  // --dry-run's part of this executor: what a submission would ask for (nothing locally).
  virtual void Cost(const StudyFile& file, const StageGraph& graph, const Store& store) const = 0;
};

// The executor `config` names.
std::unique_ptr<Executor> MakeExecutor(const ExecutorConfig& config);
// The executor whose submissions `study_folder` records (the local one when none).
std::unique_ptr<Executor> SubmittedExecutor(const std::string& study_folder);

}  // namespace grain
