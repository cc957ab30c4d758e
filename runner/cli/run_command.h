#pragma once
// `grain run STUDY.yaml`: the stage graph of a study, executed against the store.
#include <string>
#include <vector>

#include "runner/pipeline/study_file.h"

namespace grain {

// The executor flags of `grain run`, over the study's executor: section (unset: -1, 0 or "").
struct ExecutorFlags {
  std::string kind;  // local, slurm or gridengine
  std::string partition, account;
  int max_parallel = -1;
  double time_factor = 0;
  int threads_per_job = 0;
  int max_minutes = -1;
  std::vector<std::string> sbatch_args;
  bool no_requeue = false;
};

struct RunRequest {
  std::string study_path;          // the study YAML
  std::string out = "out";         // <out>/store and <out>/studies
  int jobs = 0;                    // jobs at once; 0 = the number of cores
  int threads = 1;                 // threads in all
  std::vector<std::string> sets;   // --set overrides
  bool dry_run = false;            // print the graph and estimates, do nothing
  std::vector<std::string> force;  // stages to redo, with the stages after them
  int log_every = 100;             // train jobs log their progress every this many steps
  ExecutorFlags executor;
  bool wait = false;  // batch: return once every task has left the queue
};

// Returns the process exit code: 0 when every stage completed (numerical failures of
// single trajectories are recorded and reported, not fatal), 1 when a job could not be
// done or no usable dataset came out (every training trajectory failed).
// Throws UserError for a bad study before any work. With a batch executor: submits and
// returns (runner/executors/batch.h).
int RunStudy(const RunRequest& request);

}  // namespace grain
